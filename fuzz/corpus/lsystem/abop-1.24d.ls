%/* ABOP Fig. 1.24d. */
n = 7
δ = 20°
ω : X
p1 : X → F[+X]F[-X]+X
p2 : F → FF
