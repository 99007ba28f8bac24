%/* ABOP Fig. 1.24b: a bracketed OL-system. */
n = 5
δ = 20°
ω : F
p1 : F → F[+F]F[-F][F]
