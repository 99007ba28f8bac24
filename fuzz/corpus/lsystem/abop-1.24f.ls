%/* ABOP Fig. 1.24f. The Eurographics 2002 tutorial "Modeling and Rendering of
   Synthetic Plants" lists it as
   "(d) 5 22,5° X { X ::= F[X]+X]+F[+FX]-X, F ::= FF }" (OCR lost "-[" and so the
   brackets no longer balance). */
n = 5
δ = 22.5°
ω : X
p1 : X → F-[[X]+X]+F[+FX]-X
p2 : F → FF
