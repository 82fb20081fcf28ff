#include "jamix/arches/statistics.hpp"

#include <fmt/format.h>
#include <gsl/gsl_cdf.h>

#include <algorithm>
#include <cmath>
#include <numeric>

#include "jamix/dem/errors.hpp"

namespace jamix::arches {

namespace {

void require_level(double level, const char* where) {
  if (!(level > 0 && level < 1)) throw InputError(fmt::format("{}: level = {}: allowed (0, 1)", where, level));
}

}  // namespace

ExponentialFit fit_exponential_tail(const std::vector<double>& x, double x_min, const std::vector<bool>& censored) {
  if (!censored.empty() && censored.size() != x.size())
    throw InputError(fmt::format("fit_exponential_tail: {} samples but {} censoring flags", x.size(), censored.size()));
  if (!std::isfinite(x_min)) throw InputError(fmt::format("fit_exponential_tail: x_min = {} is not finite", x_min));
  ExponentialFit fit;
  fit.x_min = x_min;
  double sum_excess = 0.0;
  std::vector<double> uncensored;
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (!std::isfinite(x[i]))
      throw InputError(fmt::format("fit_exponential_tail: sample {} = {} is not finite", i, x[i]));
    if (x[i] < x_min) continue;
    ++fit.samples;
    sum_excess += x[i] - x_min;
    if (censored.empty() || !censored[i]) {
      ++fit.events;
      uncensored.push_back(x[i] - x_min);
    }
  }
  if (fit.events == 0)
    throw InputError(fmt::format("fit_exponential_tail: no uncensored sample >= x_min = {} ({} samples in all)", x_min,
                                 x.size()));
  if (!(sum_excess > 0))
    throw InputError(fmt::format("fit_exponential_tail: every sample equals x_min = {}: no tail to fit", x_min));
  fit.rate = static_cast<double>(fit.events) / sum_excess;
  fit.rate_stderr = fit.rate / std::sqrt(static_cast<double>(fit.events));
  // KS distance of the uncensored excesses against 1 - exp(-rate y) (meaningful when few are censored).
  std::sort(uncensored.begin(), uncensored.end());
  const double n = static_cast<double>(uncensored.size());
  for (std::size_t i = 0; i < uncensored.size(); ++i) {
    const double f = 1.0 - std::exp(-fit.rate * uncensored[i]);
    fit.ks_distance = std::max({fit.ks_distance, std::abs((i + 1) / n - f), std::abs(f - i / n)});
  }
  return fit;
}

GeometricFit fit_geometric_tail(const std::vector<long>& s, long s_min) {
  GeometricFit fit;
  fit.s_min = s_min;
  double sum = 0.0;
  for (long v : s)
    if (v >= s_min) {
      ++fit.samples;
      sum += static_cast<double>(v - s_min);
    }
  if (fit.samples == 0)
    throw InputError(fmt::format("fit_geometric_tail: no sample >= s_min = {} ({} samples in all)", s_min, s.size()));
  if (!(sum > 0))
    throw InputError(fmt::format("fit_geometric_tail: every sample equals s_min = {}: no tail to fit", s_min));
  const double n = static_cast<double>(fit.samples);
  fit.mean_excess = sum / n;
  fit.q = fit.mean_excess / (1.0 + fit.mean_excess);
  fit.rate = -std::log(fit.q);
  fit.rate_stderr = (1.0 - fit.q) / std::sqrt(fit.q * n);
  return fit;
}

MeanEstimate mean_with_ci(const std::vector<double>& x, double level) {
  require_level(level, "mean_with_ci");
  if (x.empty()) throw InputError("mean_with_ci: empty sample");
  for (std::size_t i = 0; i < x.size(); ++i)
    if (!std::isfinite(x[i])) throw InputError(fmt::format("mean_with_ci: sample {} = {} is not finite", i, x[i]));
  MeanEstimate m;
  m.n = x.size();
  m.level = level;
  m.mean = std::accumulate(x.begin(), x.end(), 0.0) / static_cast<double>(m.n);
  if (m.n < 2) return m;
  double ss = 0.0;
  for (double v : x) ss += (v - m.mean) * (v - m.mean);
  m.stddev = std::sqrt(ss / static_cast<double>(m.n - 1));
  m.stderr_mean = m.stddev / std::sqrt(static_cast<double>(m.n));
  const double t = gsl_cdf_tdist_Pinv(0.5 + 0.5 * level, static_cast<double>(m.n - 1));
  m.ci_lo = m.mean - t * m.stderr_mean;
  m.ci_hi = m.mean + t * m.stderr_mean;
  return m;
}

std::vector<SurvivalPoint> kaplan_meier(const std::vector<double>& durations, const std::vector<bool>& censored) {
  if (censored.size() != durations.size())
    throw InputError(
        fmt::format("kaplan_meier: {} durations but {} censoring flags", durations.size(), censored.size()));
  std::vector<std::size_t> order(durations.size());
  std::iota(order.begin(), order.end(), 0);
  for (std::size_t i = 0; i < durations.size(); ++i)
    if (!std::isfinite(durations[i]) || durations[i] < 0)
      throw InputError(fmt::format("kaplan_meier: duration {} = {}: must be finite and >= 0", i, durations[i]));
  std::sort(order.begin(), order.end(), [&](auto a, auto b) { return durations[a] < durations[b]; });
  std::vector<SurvivalPoint> out;
  double s = 1.0, greenwood = 0.0;
  std::size_t at_risk = durations.size();
  for (std::size_t i = 0; i < order.size();) {
    const double t = durations[order[i]];
    std::size_t ended = 0, removed = 0;
    for (; i < order.size() && durations[order[i]] == t; ++i, ++removed)
      if (!censored[order[i]]) ++ended;
    if (ended > 0) {
      const double n = static_cast<double>(at_risk), d = static_cast<double>(ended);
      s *= 1.0 - d / n;
      if (n > d) greenwood += d / (n * (n - d));
      out.push_back({t, s, s * std::sqrt(greenwood), at_risk, ended});
    }
    at_risk -= removed;
  }
  return out;
}

RateEstimate poisson_rate(long events, double exposure, double level) {
  require_level(level, "poisson_rate");
  if (events < 0) throw InputError(fmt::format("poisson_rate: events = {}: must be >= 0", events));
  if (!(exposure >= 0) || !std::isfinite(exposure))
    throw InputError(fmt::format("poisson_rate: exposure = {}: must be finite and >= 0", exposure));
  RateEstimate r;
  r.events = events;
  r.exposure = exposure;
  if (exposure == 0.0) return r;
  const double alpha = 1.0 - level, n = static_cast<double>(events);
  r.rate = n / exposure;
  r.stderr_rate = std::sqrt(n) / exposure;
  r.ci_lo = events == 0 ? 0.0 : gsl_cdf_chisq_Pinv(0.5 * alpha, 2.0 * n) / (2.0 * exposure);
  r.ci_hi = gsl_cdf_chisq_Pinv(1.0 - 0.5 * alpha, 2.0 * n + 2.0) / (2.0 * exposure);
  return r;
}

}  // namespace jamix::arches
