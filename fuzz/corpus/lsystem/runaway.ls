%n = 100
ω : A
p1 : A → AA
