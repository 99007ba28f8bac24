%/* Phyllotaxis of a sunflower head (ABOP §4.1, Vogel's model), as written in the
   Eurographics 2002 tutorial "Modeling and Rendering of Synthetic Plants":
   A(n) ::= +(137.5)[f(√n) C]A(n+1) with the conditional sub-systems for seeds S and
   blossoms R, M, N, O, P. The tutorial writes C; here C(n) (the conditions read C's
   parameter). The tutorial gives no axiom or step count: the axiom
   adds a stalk F(150) (six times the head radius √620 ≈ 25) and pitches the turtle so
   the head lies horizontally on top. */
n = 620
ω : !(1)F(150)&(90)A(0)
A(n) ::= +(137.5)[f(√n)C(n)]A(n+1)
C(n) : n ≤ 440 ::= ~S
C(n) : 440 < n ≤ 565 ::= ~R
C(n) : 565 < n ≤ 580 ::= ~M
C(n) : 580 < n ≤ 595 ::= ~N
C(n) : 595 < n ≤ 610 ::= ~O
C(n) : 610 < n ::= ~P
