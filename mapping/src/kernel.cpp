#include "jamix/mapping/kernel.hpp"

#include <fmt/format.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>

#include "jamix/dem/errors.hpp"

namespace jamix::mapping {

void KernelOptions::validate() const {
  if (cells < 1 || cells > 20000)
    throw InputError(fmt::format("kernel.cells = {}: need 1 <= cells <= 20000 (P is dense, n^2 doubles)", cells));
  if (!(width > 0.0) || !std::isfinite(width))
    throw InputError(fmt::format("kernel.width = {} d: need a finite width > 0", width));
}

int TransferKernel::cell_of(double x) const {
  const int c = static_cast<int>(std::floor(x / width * cells));
  return std::clamp(c, 0, cells - 1);
}

std::size_t TransferKernel::empty_columns() const {
  return static_cast<std::size_t>(std::count(empty_column.begin(), empty_column.end(), true));
}

TransferKernel learn_kernel(std::span<const MapSample> samples, const KernelOptions& options) {
  options.validate();
  if (samples.empty()) throw InputError("kernel: no samples; need at least one (x, x_next) pair");
  check_samples_in_domain(samples, 0.0, options.width);
  TransferKernel k;
  k.cells = options.cells;
  k.width = options.width;
  const int n = options.cells;
  Eigen::MatrixXd counts = Eigen::MatrixXd::Zero(n, n);
  k.column_samples.assign(n, 0);
  for (const auto& s : samples) {
    const int j = k.cell_of(s.x), i = k.cell_of(s.x_next);
    counts(i, j) += 1.0;
    ++k.column_samples[j];
  }
  k.P = Eigen::MatrixXd::Zero(n, n);
  k.P_stderr = Eigen::MatrixXd::Zero(n, n);
  k.empty_column.assign(n, false);
  for (int j = 0; j < n; ++j) {
    const double nj = static_cast<double>(k.column_samples[j]);
    if (nj == 0.0) {
      k.P(j, j) = 1.0;
      k.empty_column[j] = true;
      continue;
    }
    for (int i = 0; i < n; ++i) {
      const double p = counts(i, j) / nj;
      k.P(i, j) = p;
      // Binomial: counts(i, j) ~ Bin(n_j, P_ij) for independent samples.
      k.P_stderr(i, j) = std::sqrt(p * (1.0 - p) / nj);
    }
  }
  return k;
}

void check_column_stochastic(const Eigen::MatrixXd& P, double tolerance) {
  if (P.rows() != P.cols() || P.rows() == 0)
    throw InputError(fmt::format("transfer matrix is {} x {}: need a non-empty square matrix", P.rows(), P.cols()));
  for (Eigen::Index j = 0; j < P.cols(); ++j) {
    double sum = 0.0;
    for (Eigen::Index i = 0; i < P.rows(); ++i) {
      const double p = P(i, j);
      if (!std::isfinite(p) || p < 0.0)
        throw InputError(fmt::format("transfer matrix P({}, {}) = {}: entries must be finite and >= 0", i, j, p));
      sum += p;
    }
    if (std::abs(sum - 1.0) > tolerance)
      throw InputError(fmt::format(
          "transfer matrix column {} sums to {}: a column-stochastic matrix needs every column sum = 1 (+/- {})", j,
          sum, tolerance));
  }
}

namespace {

TransferSpectrum spectrum_of(const Eigen::MatrixXd& P) {
  Eigen::EigenSolver<Eigen::MatrixXd> solver(P, /*computeEigenvectors=*/false);
  if (solver.info() != Eigen::Success) throw InputError("transfer matrix: the eigenvalue solver did not converge");
  const Eigen::VectorXcd ev = solver.eigenvalues();
  TransferSpectrum s;
  s.cells_used = static_cast<int>(P.rows());
  s.eigenvalues.assign(ev.data(), ev.data() + ev.size());
  std::sort(s.eigenvalues.begin(), s.eigenvalues.end(),
            [](const auto& a, const auto& b) { return std::abs(a) > std::abs(b); });
  // Leading = closest to 1 (a permutation has several of modulus 1; the one
  // that is 1 belongs to the invariant density).
  std::size_t lead = 0;
  for (std::size_t k = 1; k < s.eigenvalues.size(); ++k)
    if (std::abs(s.eigenvalues[k] - 1.0) < std::abs(s.eigenvalues[lead] - 1.0)) lead = k;
  s.leading = s.eigenvalues[lead];
  s.leading_is_one = std::abs(s.leading - 1.0) < 1e-8;
  s.lambda2_modulus = 0.0;
  for (std::size_t k = 0; k < s.eigenvalues.size(); ++k)
    if (k != lead) s.lambda2_modulus = std::max(s.lambda2_modulus, std::abs(s.eigenvalues[k]));
  // Round-off can put |lambda_2| a hair above 1 for a permutation; the rate is then 0, not negative.
  const double m = std::min(s.lambda2_modulus, 1.0);
  s.mixing_rate = m > 0.0 ? -std::log(m) : std::numeric_limits<double>::infinity();
  return s;
}

}  // namespace

TransferSpectrum transfer_spectrum(const Eigen::MatrixXd& P) {
  check_column_stochastic(P);
  return spectrum_of(P);
}

TransferSpectrum transfer_spectrum(const TransferKernel& kernel) {
  check_column_stochastic(kernel.P);
  std::vector<int> keep;
  for (int j = 0; j < kernel.cells; ++j)
    if (!kernel.empty_column[j]) keep.push_back(j);
  if (keep.empty()) throw InputError("transfer kernel: every column is empty; no samples to take a spectrum of");
  const int m = static_cast<int>(keep.size());
  Eigen::MatrixXd Q(m, m);
  double excluded = 0.0;
  for (int b = 0; b < m; ++b) {
    double kept_mass = 0.0;
    for (int a = 0; a < m; ++a) {
      Q(a, b) = kernel.P(keep[a], keep[b]);
      kept_mass += Q(a, b);
    }
    excluded = std::max(excluded, 1.0 - kept_mass);
    if (kept_mass <= 0.0) {
      // Everything from this cell lands in unvisited cells: treat as staying.
      Q.col(b).setZero();
      Q(b, b) = 1.0;
    } else {
      Q.col(b) /= kept_mass;
    }
  }
  TransferSpectrum s = spectrum_of(Q);
  s.cells_excluded = kernel.cells - m;
  s.excluded_mass = excluded;
  return s;
}

RefinementCheck refinement_check(std::span<const MapSample> samples, const KernelOptions& coarsest) {
  coarsest.validate();
  RefinementCheck r;
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (int level = 0; level < 3; ++level) {
    KernelOptions o = coarsest;
    o.cells = coarsest.cells << level;
    const TransferSpectrum s = transfer_spectrum(learn_kernel(samples, o));
    r.cells[level] = o.cells;
    r.lambda2[level] = s.lambda2_modulus;
    r.mixing_rate[level] = s.mixing_rate;
    lo = std::min(lo, s.lambda2_modulus);
    hi = std::max(hi, s.lambda2_modulus);
  }
  r.spread = hi - lo;
  return r;
}

}  // namespace jamix::mapping
