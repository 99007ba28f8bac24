%/* ABOP Fig. 1.24c. The Eurographics 2002 tutorial "Modeling and Rendering of
   Synthetic Plants" lists it as
   "(b) 4 22,5° F { F ::= FF-[F+F+F][+F-F-F] }" (OCR lost two signs). */
n = 4
δ = 22.5°
ω : F
p1 : F → FF-[-F+F+F]+[+F-F-F]
