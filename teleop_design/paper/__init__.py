"""The paper reproduced: Biggers, Jacobsen & Davis, *Linear Analysis of a Force Reflective
Teleoperator*.

Modules, in the order data flows through them:

- :mod:`~teleop_design.paper.results`: the frozen results, the frequency bands and the paper's
  printed numbers;
- :mod:`~teleop_design.paper.locus`: each figure's root locus and what is read off it (bands,
  first crossings, pole-zero-pole triads);
- :mod:`~teleop_design.paper.stiffness`: "half as stiff" (section 4.1);
- :mod:`~teleop_design.paper.lag`: Figure 9's lag, and section 5 with a true delay;
- :mod:`~teleop_design.paper.claims`: each qualitative statement checked;
- :mod:`~teleop_design.paper.reproduce`: :func:`~teleop_design.paper.reproduce.reproduce`,
  everything at once (numerics only: no files, no printing, no plots);
- :mod:`~teleop_design.paper.report`: the only module that reads problem files and writes the
  figures (PNG) and ``report.md``.
"""
