%/* A growing tree: new segments of constant length, older ones elongate and thicken
   (ABOP §2.2), as written in the lecture notes "Procedural Modeling and L-systems".
   The notes give no step count; n is added. Their OCR reads p2's parameter l as 1
   ("F(1) : * → F(1*lr)"); restored. */
n = 7
#define d1 94.74      /* divergence angle 1 */
#define d2 132.63   /* divergence angle 2 */
#define a 18.95       /* branching angle */
#define lr 1.109    /* elongation rate */
#define vr 1.732    /* width increase rate */

ω : !(1)F(200)/(45)A
p1 : A : * → !(vr)F(50) [&(a)F(50)A]/(d1)
      [&(a)F(50)A]/(d2) [&(a)F(50)A]
p2 : F(l) : * → F(l*lr)
p3 : !(w) : * → !(w*vr)
