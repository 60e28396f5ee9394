// vorotrack — exact and tracked Voronoi-cell volumes.  Include this one header.
#pragma once

#include "tolerance.hpp"
#include "cell.hpp"
#include "lasserre.hpp"
#include "engine.hpp"
#include "batch.hpp"
#include "tracker.hpp"
#include "domain.hpp"
#include "particle_rows.hpp"
#include "particles.hpp"
#include "particle_cells.hpp"
#include "cell_pressure.hpp"
#include "tracked_particles.hpp"
