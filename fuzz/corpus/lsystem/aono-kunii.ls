%/* Tree-like structures of Aono and Kunii (ABOP §2.2), as written in the lecture
   notes "Procedural Modeling and L-systems" (the successor of p1 and p2 wraps onto a
   second line). The notes' OCR reads the parameter l as the digit 1
   ("A(1,w) … F(1)"); ABOP has l, restored here. */
n = 10
#define r1 0.9 /* contraction ratio 1 */
#define r2 0.7 /* contraction ratio 2 */
#define a1 10 /* branching angle 1 */
#define a2 60 /* branching angle 2 */
#define wr 0.707 /* width decrease rate */

ω : A(1,10)
p1 : A(l,w) : * → !(w)F(l)[&(a1)B(l*r1,w*wr)]
      / (180)[&(a2)B(l*r2,w*wr)]
p2 : B(l,w) : * → !(w)F(l)[+(a1)$B(l*r1,w*wr)]
      [- (a2)$B(l*r2,w*wr)]
