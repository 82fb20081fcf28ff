#include "jamix/study/analysis/flow.hpp"

#include <fmt/format.h>
#include <gsl/gsl_fit.h>

#include <algorithm>
#include <cmath>

#include "jamix/dem/errors.hpp"

namespace jamix::study {

FlowRate flow_rate(const std::vector<double>& times, double t0, double t1, int blocks) {
  FlowRate r;
  if (!(t1 > t0) || blocks < 2) return r;
  std::vector<double> per_block(blocks, 0.0);
  const double width = (t1 - t0) / blocks;
  for (double t : times) {
    if (t < t0 || t >= t1) continue;
    ++r.count;
    per_block[std::min(blocks - 1, static_cast<int>((t - t0) / width))] += 1.0;
  }
  r.rate = static_cast<double>(r.count) / (t1 - t0);
  double ss = 0.0;
  for (double b : per_block) ss += (b / width - r.rate) * (b / width - r.rate);
  r.error = std::sqrt(ss / (blocks - 1) / blocks);
  return r;
}

nlohmann::json flow_summary(const std::vector<std::vector<double>>& exit_times, double t_end) {
  const double t0 = flow_window_start(t_end);
  nlohmann::json rates = nlohmann::json::array(), errors = nlohmann::json::array(), counts = nlohmann::json::array();
  double total = 0.0, total_var = 0.0;
  std::vector<double> all;
  for (const auto& times : exit_times) {
    const FlowRate r = flow_rate(times, t0, t_end);
    rates.push_back(r.rate);
    errors.push_back(r.error);
    counts.push_back(times.size());
    all.insert(all.end(), times.begin(), times.end());
  }
  const FlowRate tot = flow_rate(all, t0, t_end);
  total = tot.rate;
  total_var = tot.error;
  return {{"flow_rate", rates},       {"flow_rate_err", errors},   {"flow_rate_total", total},
          {"flow_rate_total_err", total_var}, {"flow_window", {t0, t_end}}, {"exits", counts}};
}

BeverlooFit fit_beverloo(const std::vector<double>& D, const std::vector<double>& W, const std::vector<double>& W_err) {
  const std::size_t n = D.size();
  if (W.size() != n || W_err.size() != n)
    throw InputError(fmt::format("beverloo: {} widths, {} rates and {} errors: give one of each per run", n, W.size(),
                                 W_err.size()));
  if (n < 3) throw InputError(fmt::format("beverloo: {} runs: the fit of C and k needs at least three widths", n));
  std::vector<double> y(n), weight(n);
  for (std::size_t i = 0; i < n; ++i) {
    if (!(W[i] > 0.0) || !(W_err[i] > 0.0))
      throw InputError(fmt::format("beverloo: the run at D = {} has flow rate {} +- {}: both must be positive", D[i],
                                   W[i], W_err[i]));
    y[i] = std::cbrt(W[i] * W[i]);
    const double sigma = (2.0 / 3.0) * W_err[i] / std::cbrt(W[i]);
    weight[i] = 1.0 / (sigma * sigma);
  }
  double b, a, cov_bb, cov_ba, cov_aa, chi2;
  gsl_fit_wlinear(D.data(), 1, weight.data(), 1, y.data(), 1, n, &b, &a, &cov_bb, &cov_ba, &cov_aa, &chi2);
  if (!(a > 0.0)) throw InputError("beverloo: the flow rate does not grow with D: no Beverloo fit");
  BeverlooFit fit;
  fit.dof = static_cast<int>(n) - 2;
  fit.chi2 = chi2;
  const double scale2 = fit.dof > 0 ? std::max(1.0, chi2 / fit.dof) : 1.0;
  fit.error_scale = std::sqrt(scale2);
  fit.C = std::pow(a, 1.5);
  fit.C_err = 1.5 * std::sqrt(a) * std::sqrt(cov_aa * scale2);
  fit.k = -b / a;
  // k = -b/a: dk/db = -1/a, dk/da = b/a^2.
  const double var_k = (cov_bb / (a * a) + b * b * cov_aa / (a * a * a * a) - 2.0 * b * cov_ba / (a * a * a)) * scale2;
  fit.k_err = std::sqrt(std::max(0.0, var_k));
  return fit;
}

}  // namespace jamix::study
