# corpus: an alias bomb
# expect-field: bomb_g
schema: silvia-emulator-faults/1
seed: 1
drop_replies: {rate: 0.01}
overheat:
- {id: 3, at_s: 1.0}

bomb_a: &a [x, x, x, x, x, x, x, x, x, x]
bomb_b: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a, *a]
bomb_c: &c [*b, *b, *b, *b, *b, *b, *b, *b, *b, *b]
bomb_d: &d [*c, *c, *c, *c, *c, *c, *c, *c, *c, *c]
bomb_e: &e [*d, *d, *d, *d, *d, *d, *d, *d, *d, *d]
bomb_f: &f [*e, *e, *e, *e, *e, *e, *e, *e, *e, *e]
bomb_g: [*f, *f, *f, *f, *f, *f, *f, *f, *f, *f]
