"""``vorotrack die-models``: the paper's die driven to full density with three contact
models side by side — the paper's linear spring-dashpot contacts, the same plus the
cell-pressure term of fix voronoi/track, and LAMMPS's MDR model.

The package: :mod:`.runner` (the models, their parameters, one LAMMPS run per model on
``data/compact/in.die_models``), :mod:`.results` (reading the folders back, local solid
fractions from the true solid volume), :mod:`.report`, :mod:`.figures`, :mod:`.command`.
"""
from .command import assemble, model_list, register

__all__ = ["assemble", "model_list", "register"]
