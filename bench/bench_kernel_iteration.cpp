// Speed of tracer iteration with a learned kernel: 1e6 tracers x 100 cycles
// (target: under 1 s on the 2-core development machine, one core).
// Kernel: 100 cells over the controlled silo's width L = 105 d, learned from
// 1e6 samples of a noisy tent-like map so every column has many entries.
// Prints the stepping time, the full iterate_tracers time (with M measured
// every cycle), tracer-steps/s and the last M.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "jamix/mapping/iteration.hpp"
#include "jamix/mapping/kernel.hpp"

using namespace jamix::mapping;

int main() {
  const double L = jamix::dem::SiloGeometry{}.width();
  std::mt19937_64 rng(2024);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::vector<MapSample> samples;
  for (int k = 0; k < 1000000; ++k) {
    const double x = unit(rng) * L;
    double y = 2.0 * std::min(x, L - x) + 2.0 * normal(rng);
    y = std::clamp(y < 0.0 ? -y : (y > L ? 2.0 * L - y : y), 0.0, L);
    samples.push_back({x, y, 0});
  }
  const TransferKernel kernel = learn_kernel(samples, KernelOptions{100, L});
  const KernelStepper stepper(kernel);
  std::size_t nonzero = 0;
  for (int j = 0; j < kernel.cells; ++j)
    for (int i = 0; i < kernel.cells; ++i) nonzero += kernel.P(i, j) > 0.0;

  const std::size_t tracers = 1000000;
  const int cycles = 100;
  std::vector<double> x(tracers);
  for (std::size_t t = 0; t < tracers; ++t) x[t] = (t + 0.5) * L / tracers;
  std::mt19937_64 step_rng(7);
  const auto t0 = std::chrono::steady_clock::now();
  for (int n = 0; n < cycles; ++n) stepper.advance(x, static_cast<std::size_t>(n), step_rng);
  const auto t1 = std::chrono::steady_clock::now();
  const double stepping = std::chrono::duration<double>(t1 - t0).count();

  MixingSetup setup;
  const auto t2 = std::chrono::steady_clock::now();
  const MixingHistory h = iterate_tracers(stepper, setup, TracerOptions{tracers, cycles, 11});
  const auto t3 = std::chrono::steady_clock::now();
  const double full = std::chrono::duration<double>(t3 - t2).count();

  const double steps = static_cast<double>(tracers) * cycles;
  std::printf("kernel: %d cells, %zu non-zero entries (mean %.1f per column)\n", kernel.cells, nonzero,
              static_cast<double>(nonzero) / kernel.cells);
  std::printf("stepping only: %zu tracers x %d cycles in %.3f s = %.3g tracer-steps/s\n", tracers, cycles, stepping,
              steps / stepping);
  std::printf("iterate_tracers (placement + M every cycle): %.3f s = %.3g tracer-steps/s; M(%d) = %.4f\n", full,
              steps / full, cycles, h.M.back());
  std::printf("target: under 1 s for stepping: %s\n", stepping < 1.0 ? "met" : "NOT met");
  return 0;
}
