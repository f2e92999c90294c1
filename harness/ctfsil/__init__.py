"""ctfsil: the Python side of the Coulomb-tether-formation SIL project.

Modules include `scenario` (loader and validator of scenario files) and `model` (the
reference plant of docs/model.md, the oracle of the comparisons). Command line:
``python -m ctfsil --help`` (sub-commands are registered in ctfsil/__main__.py).
"""
