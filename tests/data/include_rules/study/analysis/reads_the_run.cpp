// Breaks the analysis rule twice, by name and by a relative path.
#include "jamix/study/analysis/mixing.hpp"
#include "jamix/study/run/scene.hpp"
#include "../run/recorder.hpp"
