#pragma once
// Steady-state value M_s of a mixing curve M(drop), the paper's way made
// numerically sound.
//
// Paper (Results, single pass): "a tenth-order polynomial is fit to the entire
// data set [...] The steady state value (M_s) is then obtained from the
// average of the polynomial-fit values over a time domain within which its
// standard deviation is less than 1%" (there 200 <= drop <= 600 of 0..800).
//
// Basis. A degree-10 fit in monomials of the raw drop (values up to ~800) has a
// design matrix whose columns range from 1 to 800^10 ~ 1e29: its condition
// number exceeds 1e28 (> 1 / machine epsilon ~ 4.5e15 by 13 orders), so the
// coefficients of a monomial fit, by normal equations or QR, carry no digit.
// We fit in Chebyshev polynomials T_k(t) of t = (2 drop - (a + b)) / (b - a),
// the data domain [a, b] mapped onto [-1, 1], solved by column-pivoted
// Householder QR; that design matrix is well conditioned (3.4 for 401 evenly
// spaced points at degree 10, tested). The fit is the same polynomial space, so this
// changes the arithmetic, not the estimator.
//
// Window rule (what "the domain within which its standard deviation is less
// than 1 %" means here, precisely):
//   1. Evaluate the fit f on `grid_points` evenly spaced drops covering
//      [a + e (b - a), b - e (b - a)], e = `end_exclusion`. The ends are left
//      out because a least-squares polynomial is least constrained there: the
//      variance of the fitted value at x is sigma^2 h(x), with the leverage
//      h(x) = b(x)^T (A^T A)^-1 b(x); for 401 evenly spaced points and degree
//      10, h at the end points is 14 times its mid-domain value and 5 % in
//      from the ends only 2.4 times (fit_leverage, tested), so the fit
//      "curls" at the ends in a way the data do not.
//   2. A window is a contiguous run of grid points [i, j]. Its spread is the
//      population standard deviation of f over those points divided by |mean|
//      (`Spread::Relative`, the default and the paper's "1 %"), or the plain
//      standard deviation (`Spread::Absolute`, for curves whose plateau is
//      near 0, e.g. boxes high above the orifices, where a relative spread is
//      meaningless).
//   3. Among windows with spread < `tolerance`, take the longest; ties go to
//      the latest (the run is meant to end in steady state).
//   4. If that longest window is shorter than `min_window_fraction` of the
//      data domain b - a (default a quarter; the paper's window was half its
//      run), there is no steady state: the result says so and carries no M_s.
//      A slowly rising curve always has short stretches that vary < 1 %: with
//      sigma = 0.01 noise, M = 0.3 x / (x + 400) on 0..800 has one of 14 % of
//      the run, a linear ramp one of 3 %; neither is a plateau.
//   5. M_s is the mean of f over the window's grid points. It inherits the
//      rule's bias: the window starts where the rise has decayed to the
//      tolerance, so for M = M_inf (1 - exp(-x / 60)) on 0..800 it starts near
//      190 (the paper found 200) and M_s sits ~0.5 % below M_inf.
#include <optional>
#include <ostream>
#include <span>
#include <string>
#include <vector>

namespace jamix::study {

/// How the spread of the fit over a window is measured against `tolerance`.
enum class Spread {
  Relative,  ///< standard deviation / |mean| (the paper's "less than 1 %")
  Absolute,  ///< standard deviation, in units of M
};

/// "relative" or "absolute", as `jamix steady --spread` and its JSON spell them.
std::string spread_name(Spread s);

struct SteadyStateDef {
  int degree = 10;                   ///< [-] polynomial degree of the fit (paper: 10)
  double tolerance = 0.01;           ///< [-] spread a window must stay below (paper: 1 %)
  Spread spread = Spread::Relative;  ///< how the spread is measured
  int grid_points = 801;             ///< [-] evaluation points of the fit over the searched domain
  double end_exclusion = 0.05;       ///< [-] fraction of the domain left out at each end (see rule 1)
  double min_window_fraction = 0.25;  ///< [-] shortest window, as a fraction of the domain, that counts

  /// Throws InputError naming the field, its value and the allowed range.
  void validate() const;
};

/// A least-squares polynomial in the Chebyshev basis on [domain_from, domain_to].
struct ChebyshevFit {
  double domain_from = 0.0;          ///< [drop] a: maps to t = -1
  double domain_to = 1.0;            ///< [drop] b: maps to t = +1
  std::vector<double> coefficients;  ///< c_k of T_k(t), k = 0..degree

  /// f(x) = sum_k c_k T_k(t(x)), by Clenshaw's recurrence.
  double operator()(double x) const;
};

/// Fits `values` against `drops` in the Chebyshev basis of the given degree.
/// Throws InputError for mismatched sizes, non-finite values, fewer than
/// degree + 1 distinct drops (the fit would not be determined), or degree < 0.
ChebyshevFit fit_chebyshev(std::span<const double> drops, std::span<const double> values, int degree);

/// Leverage h(x) = b(x)^T (A^T A)^-1 b(x) of a degree-`degree` least-squares
/// fit to data at `drops`, at each point of `at` (b(x) = T_k(t(x)), A the
/// design matrix). Var f(x) = sigma^2 h(x) for independent noise of variance
/// sigma^2: this is what makes the ends of a polynomial fit unreliable.
std::vector<double> fit_leverage(std::span<const double> drops, int degree, std::span<const double> at);

/// 2-norm condition number sigma_max / sigma_min of the least-squares design
/// matrix, by Jacobi SVD. `monomial` = true gives A_jk = x_j^k of the raw x
/// (what a naive fit solves); false gives A_jk = T_k(t_j) on the data domain.
/// For the monomial matrix of drop in [0, 800] the true value is far beyond
/// what double precision resolves; see monomial_condition_lower_bound.
double design_condition_number(std::span<const double> drops, int degree, bool monomial);

/// Rigorous lower bound of the monomial design matrix's condition number:
/// max_k ||column k|| / min_k ||column k|| (sigma_max >= every column norm >=
/// sigma_min), computed without any ill-conditioned arithmetic.
double monomial_condition_lower_bound(std::span<const double> drops, int degree);

/// A contiguous run f[from..to] of grid values (rules 2-3).
struct GridWindow {
  int from = -1;        ///< first index, -1 when no window of >= 2 points is below tolerance
  int to = -1;          ///< last index (inclusive)
  double mean = 0.0;    ///< mean of f over the window
  double spread = 0.0;  ///< spread (rule 2) of f over the window
  bool found() const { return from >= 0; }
};

/// The longest run of at least two consecutive values whose spread is below
/// `tolerance`; among equally long runs the latest. Pure; O(n^2) at worst.
GridWindow longest_window_below(std::span<const double> f, double tolerance, Spread spread);

struct SteadyStateResult {
  bool steady = false;                ///< a window satisfying the rule was found
  std::optional<double> M_s;          ///< [-] mean of the fit over the window; empty if not steady
  std::optional<double> window_from;  ///< [drop] first grid point of the window
  std::optional<double> window_to;    ///< [drop] last grid point of the window
  /// [-] standard error of M_s from the raw data: the window's points split
  /// into 4 blocks of consecutive points (mapping::batch_means: every point,
  /// block sizes differing by at most one), sd(block means of M) / 2; absent
  /// below 8 points. Blocks, not points: the oscillations about M_s are
  /// correlated over a period.
  std::optional<double> M_s_error;
  double window_spread = 0.0;         ///< spread (rule 2) over the chosen window (or the best short one)
  double longest_fraction = 0.0;      ///< [-] length of the longest window below tolerance / domain length
  std::string reason;                 ///< why there is no steady state (empty when steady)
  ChebyshevFit fit;                   ///< the fitted polynomial (for plotting it dashed, as the paper does)
  int points = 0;                     ///< [-] data points fitted
  int degree = 0;                     ///< [-] degree used
  double residual_rms = 0.0;          ///< [M] sqrt(mean (M_j - f(drop_j))^2)
  double condition_number = 0.0;      ///< [-] of our Chebyshev design matrix
  double monomial_condition_number = 0.0;  ///< [-] of the raw-drop monomial design matrix (SVD estimate)
  double monomial_condition_bound = 0.0;   ///< [-] rigorous lower bound of the same
};

/// Fits and applies the window rule. Throws InputError on bad data or def.
SteadyStateResult steady_state(std::span<const double> drops, std::span<const double> values,
                               const SteadyStateDef& def = {});

/// Reads a CSV with a header naming at least the columns `drop` and
/// `value_column` (any order, extra columns ignored, blank lines and lines
/// starting with '#' skipped). Throws InputError naming the file, line and
/// column for a missing column, a short row, a non-number or NaN/inf.
struct CurveData {
  std::vector<double> drop;
  std::vector<double> value;
};
CurveData read_curve_csv(const std::string& csv_path, const std::string& value_column = "M");

/// The JSON object `jamix steady` prints (keys: steady, M_s, window, points,
/// degree, residual_rms, tolerance, spread, window_spread, domain,
/// condition_number, monomial_condition_number, monomial_condition_bound,
/// basis, coefficients, reason when not steady, and column: the name of the
/// fitted CSV column; M_s and window are null when not steady).
std::string steady_state_json(const SteadyStateResult& result, const SteadyStateDef& def,
                              const std::string& column = "M");

/// `jamix steady --csv FILE [--column C] [--spread S] [--tolerance X]`: reads
/// columns drop and C (default M), applies the rule with `def` (the CLI's
/// --spread and --tolerance), prints steady_state_json's object and a newline
/// to `out`; the two-argument form is column M
/// with the default rule. Returns 0 when a steady state was found, 1 when the
/// curve has none (the JSON says why). Bad input throws InputError (the CLI
/// turns that into exit status 2).
int steady_command(const std::string& csv_path, std::ostream& out);
int steady_command(const std::string& csv_path, std::ostream& out, const SteadyStateDef& def,
                   const std::string& value_column = "M");

}  // namespace jamix::study
