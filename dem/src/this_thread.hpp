#pragma once
// Private to dem/src: the thread number inside an OpenMP parallel region.
#ifdef _OPENMP
#include <omp.h>
#endif

namespace jamix::dem {

/// This thread's number inside a parallel region (0 outside one, or without OpenMP).
inline int this_thread() {
#ifdef _OPENMP
  return omp_get_thread_num();
#else
  return 0;
#endif
}

}  // namespace jamix::dem
