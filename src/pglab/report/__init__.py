"""The report: reports/index.html and reports/report.pdf built from results/<stage>.json and plots/<stage>/*.csv.

:mod:`pglab.report.base` holds what every section builds (Section, Figure,
Table, Tracked, formatting), :mod:`pglab.report.claims` the lecture's claims
and the verdict rule, one ``*_section`` module per part of the lecture, and
:mod:`pglab.report.sections` the section list in the lecture's order.
"""
