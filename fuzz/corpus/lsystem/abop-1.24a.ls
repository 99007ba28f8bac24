%/* ABOP Fig. 1.24a: a bracketed OL-system (Prusinkiewicz & Lindenmayer 1990).
   The Eurographics 2002 tutorial "Modeling and Rendering of Synthetic Plants"
   lists it as "(a) 5 25,7° F { F ::= F[+F][F]F }" (the OCR lost the '-' of
   F[+F]F[-F]F). */
n = 5
δ = 25.7°
ω : F
p1 : F → F[+F]F[-F]F
