%/* Ternary tree-like structures (ABOP §2.2, L-system 2.8 and Fig. 2.8a): every apex
   forks into three branches; older internodes elongate and thicken, and gravity
   tropism bends the branches (T = (0,-1,0), e = 0.22). */
n = 6
tropism = (0, -1, 0)
elasticity = 0.22
#define d1 94.74   /* divergence angle 1 */
#define d2 132.63  /* divergence angle 2 */
#define a 18.95    /* branching angle */
#define lr 1.109   /* elongation rate */
#define vr 1.732   /* width increase rate */

ω : !(1)F(200)/(45)A
p1 : A : * → !(vr)F(50)[&(a)F(50)A]/(d1)[&(a)F(50)A]/(d2)[&(a)F(50)A]
p2 : F(l) : * → F(l*lr)
p3 : !(w) : * → !(w*vr)
