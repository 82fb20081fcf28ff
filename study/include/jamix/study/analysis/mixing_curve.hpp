#pragma once
// A run's mixing curve (RUN/mixing.csv: t,drop,M,M_z<h>... as run.cpp writes
// it) and its mean over a window of mean drop, the measure the single-pass
// comparisons quote where the paper's steady-state fit finds no window.
#include <string>
#include <vector>

namespace jamix::study {

struct MixingCurve {
  std::vector<double> t;                ///< [tau]
  std::vector<double> drop;             ///< [d] mean drop
  std::vector<double> heights;          ///< [d] box heights, from the M_z<h> columns
  std::vector<std::vector<double>> M;   ///< [-] M[k][row] at heights[k]
};

/// mixing.csv's header, "t,drop,M,M_z<h>..." for the box heights [d] (M is the first height's, as `jamix steady`
/// reads it), and one row of it; every writer of a mixing.csv (the run, the models, remeasure-mixing) uses these.
std::string mixing_csv_header(const std::vector<double>& heights);
std::string mixing_csv_row(double t, double drop, const std::vector<double>& M);

/// Reads a mixing.csv. A last line without its newline (cut by a crash) is
/// dropped. Throws InputError naming the file (and line) when it cannot be
/// opened, has no M_z<h> column, or a row has the wrong number of fields or a
/// field that is not a number.
MixingCurve read_mixing_csv(const std::string& path);

/// A run's box fractions (RUN/mixing_boxes.csv: t,drop,phi_z<h>_o<k>..., the
/// rows of mixing.csv box by box; run_state.hpp writes it).
struct MixingBoxes {
  std::vector<double> t;                             ///< [tau]
  std::vector<double> drop;                          ///< [d] mean drop
  std::vector<double> heights;                       ///< [d] box heights, in the file's order
  int orifices = 0;                                  ///< boxes per height
  std::vector<std::vector<std::vector<double>>> phi; ///< [-] phi[h][k - 1][row] = N_k(t) / N_k(0)
};
/// Reads a mixing_boxes.csv, as read_mixing_csv reads a mixing.csv (a cut last
/// line dropped; InputError naming the file and line otherwise). Its columns
/// must be phi_z<h>_o<k> with k = 1..n for each height in turn.
MixingBoxes read_mixing_boxes_csv(const std::string& path);
/// The boxes over orifice k (1-based) as a MixingCurve (M[h] = phi of that box
/// at heights[h]), so that mixing_window gives a box's window mean.
MixingCurve box_curve(const MixingBoxes& boxes, int orifice);

/// Mean of M over the rows with drop in [from, to], and the error of that
/// mean from `blocks` consecutive block means of equal length (sd / sqrt(blocks)):
/// the rows are correlated, the blocks nearly independent once each spans
/// several d of drop.
struct MixingWindow {
  double from = 0.0, to = 0.0;  ///< [d] the window asked for, `to` clipped to the curve's last drop
  double mean = 0.0;            ///< [-]
  double error = 0.0;           ///< [-] standard error from the block means
  int rows = 0;                 ///< rows used: blocks x floor(rows in the window / blocks)
};
/// The integrated autocorrelation time of a series, tau_int = 1/2 + sum_{k=1..W} rho(k), with Sokal's
/// self-consistent window: the smallest W >= c tau_int(W) (A. Sokal, "Monte Carlo methods in statistical
/// mechanics", 1996, sec. 3; c = 5 there for nearly exponential decay). The variance of the mean of N rows is then
/// 2 tau_int sigma^2 / N. For an AR(1) series of coefficient phi, tau_int = (1 + phi) / (2 (1 - phi)).
struct Autocorrelation {
  double tau = 0.5;        ///< [rows] 0.5: uncorrelated
  int window = 0;          ///< [rows] the W the sum stopped at
  bool converged = false;  ///< false: W reached N / 4 first, so tau is a lower bound
};
/// Throws InputError for fewer than 8 values.
Autocorrelation integrated_autocorrelation(const std::vector<double>& x, double c = 5.0);

/// Throws InputError when the window holds fewer than 2 x blocks rows, or
/// blocks < 2, or height_index is out of range.
MixingWindow mixing_window(const MixingCurve& curve, std::size_t height_index, double from, double to, int blocks = 4);

/// How far apart along the drop two rows of a window must be to be independent: the integrated autocorrelation
/// time of the window's rows (integrated_autocorrelation) times their mean spacing. Blocks shorter than a few of
/// these are correlated, and then mixing_window's block error is too small.
struct MixingCorrelation {
  double correlation = 0.0;  ///< [d of drop]
  double error = 0.0;        ///< [-] standard error of the window mean from it: sd sqrt(2 tau_int / N), N rows
  bool converged = false;    ///< false: the window is too short to find tau_int; both are lower bounds
  int rows = 0;              ///< rows in the window
};
/// Throws InputError when the window holds fewer than 8 rows or height_index is out of range.
MixingCorrelation window_correlation(const MixingCurve& curve, std::size_t height_index, double from, double to);

}  // namespace jamix::study
