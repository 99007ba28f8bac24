%/* A developmental model of crocuses (ABOP chapter 3), as written in the lecture
   notes "Procedural Modeling and L-systems": a vegetative apex a(t) forms leaves
   until the switch time Ta, then a flowering apex A makes a flower K that grows for
   TK steps. The notes give no step count; n is added. Their OCR reads p6's
   parameter l as 1 ("F(1) : 1 < 2 → F(1+0.2)"); restored.
   #include names the predefined leaf and flower shapes (accepted and ignored: the
   surfaces are placed as ~L and ~K instances with their stage). */
n = 14
#define Ta 7          /* developmental switch time */
#define TL 9          /* leaf growth limit */
#define TK 5          /* flower growth limit */
#include L(0),L(1),...,L(TL) /* leaf shapes */
#include K(0),K(1),...,K(TK) /* flower shapes */

ω : a(1)
p1 : a(t) : t < Ta → F(1)[&(30)~L(0)]/(137.5)a(t+1)
p2 : a(t) : t = Ta → F(20)A
p3 : A : * → ~K(0)
p4 : L(t) : t < TL → L(t+1)
p5 : K(t) : t < TK → K(t+1)
p6 : F(l) : l < 2 → F(l+0.2)
