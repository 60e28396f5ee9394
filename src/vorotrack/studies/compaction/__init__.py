"""``vorotrack compact``: the paper's die-compaction study on LAMMPS.

The case: 100 spheres of d = 1 mm (1450 kg/m^3) in a cylindrical die of D = 5 mm, SI units,
the upper punch (a moving plane region) lowered at 5 mm/s onto a settled bed, the linear
spring-dashpot contact model of ``data/compact/die_contacts.lmp``, time step 0.138 us.
Each mode runs the wheel's ``lmp`` in a subprocess (under ``mpiexec`` for ``--np`` > 1)
in its own folder ``OUT/<mode>/`` and keeps its results there (``result.json`` with the
settings that made it, the thermo log, the fix's records file, a dump of the first and
last step), so that modes can be run separately; the table, Fig. 5 and ``report.md`` are
assembled from every mode folder present in ``OUT``, which must share one setting.

Modes: ``approx_<eps>`` (fix voronoi/track mode approx epsilon eps: the paper's update rule),
``tol_<tol>`` (mode approx with ``rule tolerance tol``: the tolerance rule), ``exact`` (mode
exact, faces no: volumes only, the paper's "exact volumes every step"), ``voronoi`` (LAMMPS'
``compute voronoi/atom`` every k steps, its cost extrapolated to every step) and ``bare``
(no fix).  With ``--check-every K`` the tracked modes also measure |eps_V| against exact
volumes every K steps (the fix's ``check K``).

The package: :mod:`.runner` (modes, start, one LAMMPS run per mode), :mod:`.results`
(reading the folders back), :mod:`.report` (tables, report.md), :mod:`.figures`,
:mod:`.columns` (the fix's outputs by name), :mod:`.command` (the CLI),
:mod:`.quick_start` (makes the shipped restart of ``--quick``).
"""
from .command import assemble, register
from .results import equal_error, load_results, read_records, table_rows
from .runner import (DEFAULT_CHECK_EVERY, DEFAULT_SEED, DEFAULT_TOLS, FULL_STEPS, QUICK_STEPS, eps_label,
                     mode_list, mode_name)

__all__ = ["assemble", "register", "equal_error", "load_results", "read_records", "table_rows",
           "DEFAULT_CHECK_EVERY", "DEFAULT_SEED", "DEFAULT_TOLS", "FULL_STEPS", "QUICK_STEPS",
           "eps_label", "mode_list", "mode_name"]
