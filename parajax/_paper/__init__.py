"""What knows the paper's printed numbers: the reproduction report and its figures.

One module per question: `reproduce` (the steps and the report writers),
`verdict` (the one grading function), `figures` (Figs. 2, 6-9), `charts`
(Figs. 3-5), `stability` and `coning` (the printed numbers of Eqs. 18-38 and
Fig. 11), `sand` (Tables 1-2). The physics modules never import this package.
See docs/reproduction.md, docs/errata.md and docs/coning.md.
"""
