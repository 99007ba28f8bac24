%/* A bush with leaves (ABOP Fig. 1.25), quoted in the Eurographics 2002 tutorial
   "Modeling and Rendering of Synthetic Plants" as
   "A ::= [&FLA]/////[&FLA]/////[&FLA], F ::= S/////F, S ::= FL,
   L ::= [^^{-f+f+f-|-f+f+f}]"; ABOP's version with widths and colours. */
n = 7
δ = 22.5°
ω : A
p1 : A → [&FL!A]/////'[&FL!A]///////'[&FL!A]
p2 : F → S/////F
p3 : S → FL
p4 : L → ['''^^{-f+f+f-|-f+f+f}]
