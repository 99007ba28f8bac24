%/* A sympodial tree: every apex stops (in a flower or a dead bud) and the axis is
   carried on by the two buds below it, one stronger than the other, as in lilac or
   horse chestnut (ABOP §2.2, sympodial branching). Successive forks are turned by d,
   so the leader swings from side to side and the crown fills out around the axis. */
n = 9
#define a1 18   /* angle of the leading lateral */
#define a2 48   /* angle of the weaker lateral */
#define r1 0.86 /* length ratio of the leader */
#define r2 0.6  /* length ratio of the weaker lateral */
#define d 90    /* roll between successive forks */
#define wr 0.707 /* width decrease rate */

ω : A(1,10)
p1 : A(l,w) : * → !(w)F(l)/(d)[&(a1)A(l*r1,w*wr)][^(a2)A(l*r2,w*wr)]
