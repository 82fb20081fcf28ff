// Allowed: run includes analysis, and its own headers by either spelling.
#include "jamix/study/analysis/mixing.hpp"
#include "jamix/study/run/scene.hpp"
#include "recorder.hpp"
