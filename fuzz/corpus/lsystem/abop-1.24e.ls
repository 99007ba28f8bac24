%/* ABOP Fig. 1.24e. The Eurographics 2002 tutorial "Modeling and Rendering of
   Synthetic Plants" lists it as
   "(c) 7 25,7° X { X ::= F[+X][X]FX, F ::= FF }" (OCR lost the '-'). */
n = 7
δ = 25.7°
ω : X
p1 : X → F[+X][-X]FX
p2 : F → FF
