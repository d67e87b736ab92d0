# Table 1 with its e < 0 half mirrored (ours, not the paper's): the cell at (ec, e) for e in
# NB, NM, NS is Table 1's with both outputs' signs flipped; columns ZO..PB are Table 1's.
# Why: Table 1 is antisymmetric, delta_d(-e, -ec) = -delta_d(e, ec), so where the force is
# above f_r (e < 0) and not falling fast it raises the damping, which in the position-based law
# m x'' + d x' = u - f slows the retreat (x' = (u - f) / d) and, on a surface moving toward the
# tool, raises the force d |x_e'| further: integrated (mode integrate) it runs away to d_max.
# Mirrored, the rules depend on |e| and on whether the error is closing (e * ec < 0) or not:
# a large error that does not close lowers d (a faster loop), an error closing fast raises it
# (braking, "more damping when the force rises fast into a stiff surface"), on either side of f_r.
# Note the prose rules 1-4 (prose.yaml) have this sign for e < 0 and the opposite for e > 0.
name: mirrored
description: >-
  Table 1 for e >= 0, its e < 0 half mirrored so that the adaptation is symmetric in the sign
  of the force error (ours; see the comment at the top of the file).
table:
  rows: ec
  columns: e
  labels: [NB, NM, NS, ZO, PS, PM, PB]
  outputs: [delta_d, delta_k]
  cells:
    NB: [NB/PB, NB/PB, NM/PM, PM/NM, PS/NS, ZO/ZO, ZO/ZO]
    NM: [NB/PB, NB/PB, NM/PM, PS/NS, PS/NS, ZO/ZO, NS/ZO]
    NS: [NM/PB, NM/PM, NM/PS, PS/NS, ZO/ZO, NS/PS, NS/PS]
    ZO: [NM/PM, NM/PM, NS/PS, ZO/ZO, NS/PS, NM/PM, NM/PM]
    PS: [NS/PM, NS/PS, ZO/ZO, NS/PS, NS/PS, NM/PM, NM/PB]
    PM: [NS/ZO, ZO/ZO, PS/NS, NM/PS, NM/PM, NM/PB, NB/PB]
    PB: [ZO/ZO, ZO/ZO, PM/NS, NM/PM, NM/PM, NB/PB, NB/PB]
