#pragma once
// Ulam / mapping-method kernel of a per-cycle map, and its spectrum.
//
// Split [0, L] into n equal cells; P(i, j) is the fraction of the samples that
// start in cell j and land in cell i (Kruijt et al. 2001, Christov, Ottino &
// Lueptow 2010-2011). Each column of P sums to 1, so a concentration vector
// evolves as C^{n+1} = P C^n, the leading eigenvalue is 1 and |lambda_2| sets
// the per-cycle mixing rate -ln|lambda_2|.
#include <Eigen/Dense>
#include <array>
#include <complex>
#include <span>
#include <string>
#include <vector>

#include "jamix/mapping/samples.hpp"

namespace jamix::mapping {

struct KernelOptions {
  int cells = 100;     ///< [-] number n of equal cells over [0, width]
  double width = 1.0;  ///< [d] domain width L (the silo's inner width)

  /// Throws InputError naming the field: cells in [1, 20000], width > 0 and finite.
  void validate() const;
};

/// A learned column-stochastic kernel with its sampling errors.
struct TransferKernel {
  int cells = 0;                             ///< [-] n
  double width = 0.0;                        ///< [d] L
  Eigen::MatrixXd P;                         ///< [-] P(i, j): fraction of cell j's samples landing in cell i
  Eigen::MatrixXd P_stderr;                  ///< [-] binomial standard error sqrt(P (1 - P) / n_j); 0 in empty columns
  std::vector<std::size_t> column_samples;   ///< [-] n_j, samples starting in cell j
  /// Column j had no samples. Its column is set to the identity (a tracer
  /// there stays there), so P stays column-stochastic; nothing is known about
  /// that cell, and transfer_spectrum(kernel) leaves such cells out.
  std::vector<bool> empty_column;

  double cell_width() const { return width / cells; }
  /// Cell of x in [0, L]; x = L belongs to the last cell.
  int cell_of(double x) const;
  std::size_t empty_columns() const;
};

/// Learns the kernel from samples on [0, options.width]. Throws InputError for
/// an empty sample set or a sample outside [0, width].
TransferKernel learn_kernel(std::span<const MapSample> samples, const KernelOptions& options);

/// Throws InputError unless P is square, finite, non-negative, and each column
/// sums to 1 within `tolerance`.
void check_column_stochastic(const Eigen::MatrixXd& P, double tolerance = 1e-9);

/// Spectrum of a transfer matrix.
struct TransferSpectrum {
  std::complex<double> leading{0, 0};  ///< eigenvalue closest to 1: must be 1 for a stochastic matrix
  bool leading_is_one = false;         ///< |leading - 1| < 1e-8
  double lambda2_modulus = 0.0;        ///< largest |lambda| among the others
  /// [1/cycle] predicted mixing rate -ln|lambda_2|: 0 for |lambda_2| = 1 (no
  /// mixing), +infinity for lambda_2 = 0.
  double mixing_rate = 0.0;
  std::vector<std::complex<double>> eigenvalues;  ///< all, by decreasing modulus
  int cells_used = 0;      ///< [-] size of the matrix solved
  int cells_excluded = 0;  ///< [-] empty cells left out (kernel overload)
  /// [-] largest column mass that went to excluded cells and was renormalised
  /// away (kernel overload); 0 when nothing was excluded.
  double excluded_mass = 0.0;
};

/// Eigenvalues of P (Eigen::EigenSolver). Validates with check_column_stochastic.
TransferSpectrum transfer_spectrum(const Eigen::MatrixXd& P);
/// Same, on the kernel restricted to its non-empty cells, with each kept
/// column renormalised over kept cells (the identity columns of empty cells
/// would add spurious eigenvalues 1).
TransferSpectrum transfer_spectrum(const TransferKernel& kernel);

/// |lambda_2| at n, 2n and 4n cells learned from the same samples.
struct RefinementCheck {
  std::array<int, 3> cells{};           ///< [-] n, 2n, 4n
  std::array<double, 3> lambda2{};      ///< [-] |lambda_2| at each
  std::array<double, 3> mixing_rate{};  ///< [1/cycle] -ln|lambda_2| at each
  double spread = 0.0;                  ///< [-] max - min of lambda2 over the three grids
};
RefinementCheck refinement_check(std::span<const MapSample> samples, const KernelOptions& coarsest);

}  // namespace jamix::mapping
