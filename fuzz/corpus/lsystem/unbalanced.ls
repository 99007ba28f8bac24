%n = 3
ω : A
p1 : A → F]]]A[
