%/* The parametric binary tree of the Eurographics 2002 tutorial "Modeling and
   Rendering of Synthetic Plants" ("let be n = 10, δ = 85°, R = 1.456, axiom
   w = A(1); only one rule: A(s) ::= F(s)[+A(s/R)][-A(s/R)]").
   R = 1.456 defines a constant, like #define. */
n = 10, δ = 85°, R = 1.456
w = A(1)
A(s) ::= F(s)[+A(s/R)][-A(s/R)]
