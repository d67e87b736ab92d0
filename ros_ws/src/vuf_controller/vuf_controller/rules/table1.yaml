# Kong & Huang 2023, Table 1: the fuzzy rule table for delta_d and delta_k (FC2).
# Rows: ec (the EC universe), columns: e (the E universe); each cell is delta_d/delta_k.
name: table1
description: >-
  Table 1 of the paper (default). Note its sign convention is the opposite of the paper's
  prose rules 1-4 (see prose.yaml).
table:
  rows: ec
  columns: e
  labels: [NB, NM, NS, ZO, PS, PM, PB]
  outputs: [delta_d, delta_k]
  cells:
    NB: [PB/NB, PB/NB, PM/NM, PM/NM, PS/NS, ZO/ZO, ZO/ZO]
    NM: [PB/NB, PB/NB, PM/NM, PS/NS, PS/NS, ZO/ZO, NS/ZO]
    NS: [PM/NB, PM/NM, PM/NS, PS/NS, ZO/ZO, NS/PS, NS/PS]
    ZO: [PM/NM, PM/NM, PS/NS, ZO/ZO, NS/PS, NM/PM, NM/PM]
    PS: [PS/NM, PS/NS, ZO/ZO, NS/PS, NS/PS, NM/PM, NM/PB]
    PM: [PS/ZO, ZO/ZO, NS/PS, NM/PS, NM/PM, NM/PB, NB/PB]
    PB: [ZO/ZO, ZO/ZO, NM/PS, NM/PM, NM/PM, NB/PB, NB/PB]
