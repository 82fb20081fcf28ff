#pragma once
// A header beside the run's sources, reached by a relative include.
