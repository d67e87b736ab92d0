# Kong & Huang 2023, Section 3.2.2, prose rules 1-4 for FC2, written out as a table.
#   (1) e negative AND ec negative (error growing)   -> k increases, d decreases
#   (2) e negative AND ec positive (error shrinking) -> k and d unchanged
#   (3) e positive AND ec positive (error growing)   -> k decreases, d increases
#   (4) e positive AND ec negative (error shrinking) -> k and d unchanged
# "Negative" is NB/NM/NS, "positive" PS/PM/PB; the size of the change is the larger of the
# two input sizes (our reading: the prose gives no magnitudes). The prose names no rule where
# e or ec is ZO: those cells are "-" (no rule), so at e = 0 or ec = 0 nothing fires and the
# output is 0. The signs are the opposite of Table 1's.
name: prose
description: >-
  The paper's prose rules 1-4, graded by the larger input size; no rule where e or ec is ZO.
table:
  rows: ec
  columns: e
  labels: [NB, NM, NS, ZO, PS, PM, PB]
  outputs: [delta_d, delta_k]
  cells:
    NB: [NB/PB, NB/PB, NB/PB, "-", ZO/ZO, ZO/ZO, ZO/ZO]
    NM: [NB/PB, NM/PM, NM/PM, "-", ZO/ZO, ZO/ZO, ZO/ZO]
    NS: [NB/PB, NM/PM, NS/PS, "-", ZO/ZO, ZO/ZO, ZO/ZO]
    ZO: ["-", "-", "-", "-", "-", "-", "-"]
    PS: [ZO/ZO, ZO/ZO, ZO/ZO, "-", PS/NS, PM/NM, PB/NB]
    PM: [ZO/ZO, ZO/ZO, ZO/ZO, "-", PM/NM, PM/NM, PB/NB]
    PB: [ZO/ZO, ZO/ZO, ZO/ZO, "-", PB/NB, PB/NB, PB/NB]
