%n = 12
ω : A(2)
p1 : A(x) → F(x)A(x*x)
