#include "osteon/metrics/statistics.h"

#include "detail/neumaier_sum.h"

#include "osteon/core/error.h"
#include "osteon/core/memory.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <numeric>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace osteon::metrics {
namespace {

// Index-order compensated sums: error independent of n, result independent of thread count.
using CompensatedSum = detail::NeumaierSum;

// The passes below run over every point of a scan (millions): they go in parallel over fixed
// blocks of kSumBlock indices, each block summed in index order, the block sums then added in
// block order. The blocks do not depend on the thread count, so neither does any result.
constexpr Eigen::Index kSumBlock = 65536;

// Compensated sums of `count` terms at once: term(i, add) calls add(k, x) for each sum k that
// index i contributes x to.
template <int count, typename Term>
std::array<double, count> block_sums(Eigen::Index n, const Term& term) {
  const Eigen::Index n_blocks = (n + kSumBlock - 1) / kSumBlock;
  std::vector<std::array<CompensatedSum, count>> partial(static_cast<std::size_t>(n_blocks));
  tbb::parallel_for(Eigen::Index{0}, n_blocks, [&](Eigen::Index b) {
    // A local accumulator, stored once: the compiler keeps it in registers.
    std::array<CompensatedSum, count> sums{};
    const auto add = [&sums](int k, double x) { sums[static_cast<std::size_t>(k)].add(x); };
    for (Eigen::Index i = b * kSumBlock; i < std::min(n, (b + 1) * kSumBlock); ++i) term(i, add);
    partial[static_cast<std::size_t>(b)] = sums;
  });
  std::array<CompensatedSum, count> total{};
  for (const auto& sums : partial) {
    for (std::size_t k = 0; k < static_cast<std::size_t>(count); ++k) total[k].add(sums[k].value());
  }
  std::array<double, count> out{};
  for (std::size_t k = 0; k < static_cast<std::size_t>(count); ++k) out[k] = total[k].value();
  return out;
}

// The lowest index in [0, n) for which bad(i) holds, or n (deterministic, checked in parallel).
template <typename Bad>
Eigen::Index first_bad_index(Eigen::Index n, const Bad& bad) {
  return tbb::parallel_reduce(
      tbb::blocked_range<Eigen::Index>(0, n, kSumBlock), n,
      [&](const tbb::blocked_range<Eigen::Index>& r, Eigen::Index first) {
        for (Eigen::Index i = r.begin(); i < r.end() && i < first; ++i) {
          if (bad(i)) return i;
        }
        return first;
      },
      [](Eigen::Index a, Eigen::Index b) { return std::min(a, b); });
}

// The number of i in [0, n) for which pred(i) holds (an integer: any blocking gives it exactly).
template <typename Pred>
std::int64_t count_where(Eigen::Index n, const Pred& pred) {
  return tbb::parallel_reduce(
      tbb::blocked_range<Eigen::Index>(0, n, kSumBlock), std::int64_t{0},
      [&](const tbb::blocked_range<Eigen::Index>& r, std::int64_t c) {
        for (Eigen::Index i = r.begin(); i < r.end(); ++i) c += pred(i) ? 1 : 0;
        return c;
      },
      [](std::int64_t a, std::int64_t b) { return a + b; });
}

void check_sample(const Eigen::Ref<const Eigen::VectorXd>& values, const Eigen::VectorXd* weights,
                  const char* what) {
  const Eigen::Index bad_value = first_bad_index(values.size(), [&](Eigen::Index i) { return !std::isfinite(values[i]); });
  if (bad_value < values.size()) {
    throw InvalidInput(std::string(what) + ": value " + std::to_string(bad_value) + " is not finite");
  }
  if (!weights) return;
  if (weights->size() != values.size()) {
    throw InvalidInput(std::string(what) + ": " + std::to_string(weights->size()) + " weights for " +
                       std::to_string(values.size()) + " values");
  }
  const Eigen::Index bad_weight = first_bad_index(
      weights->size(), [&](Eigen::Index i) { return !std::isfinite((*weights)[i]) || (*weights)[i] < 0; });
  if (bad_weight < weights->size()) {
    throw InvalidInput(std::string(what) + ": weight " + std::to_string(bad_weight) + " must be finite and >= 0, got " +
                       std::to_string((*weights)[bad_weight]));
  }
}

// Order-preserving bit keys of finite doubles other than -0: unsigned order of the keys is
// the numeric order of the values, and the map is invertible.
inline std::uint64_t order_key(double x) {
  std::uint64_t b;
  std::memcpy(&b, &x, sizeof b);
  return (b >> 63) ? ~b : b | (std::uint64_t{1} << 63);
}
inline double from_order_key(std::uint64_t k) {
  const std::uint64_t b = (k >> 63) ? k & ~(std::uint64_t{1} << 63) : ~k;
  double x;
  std::memcpy(&x, &b, sizeof x);
  return x;
}

// ---------------------------------------------------------------------------------------------
// Radix select: order statistics of a multiset of 64-bit keys without sorting it.
//
// Why: the summary of n unit-weight values needs a handful of order statistics (the two around
// each quantile's position) and a few counts (values <= each tolerance, values per histogram
// bin), not the whole order; sorting 6.7M keys was most of the statistics phase. A histogram of
// the keys by their top bits (relative to the smallest key) tells in which bucket each wanted
// rank lies and how many keys lie in the buckets below each bound; only the keys of those few
// buckets are gathered, and the same is done within them until they are small enough to sort.
// The answers are exact: the key of rank r is the key of rank r - below[b] within its bucket b,
// and #keys <= K is below[b] + #keys <= K within K's bucket, because buckets are contiguous key
// ranges in key order. Counts are integers and the passes run over fixed blocks, so nothing
// depends on the thread count.

int bit_width(std::uint64_t x) { return x == 0 ? 0 : 64 - __builtin_clzll(x); }

// A question about a multiset of keys: the key of 0-based rank `arg` in ascending order
// (kSelect), or the number of keys <= `arg` (kAtMost).
struct KeyQuery {
  enum Kind { kSelect, kAtMost };
  Kind kind = kSelect;
  std::uint64_t arg = 0;
  std::uint64_t answer = 0;
};

// The keys of one gathered bucket, as a source for the next level (one type, so that the
// recursion instantiates one function).
struct KeyArray {
  const std::uint64_t* keys;
  bool operator()(std::size_t i, std::uint64_t& k) const {
    k = keys[i];
    return true;
  }
};

constexpr std::size_t kSortBelow = 1024;      // smaller multisets are sorted outright
constexpr std::size_t kSelectBlock = 65536;   // keys per block at least
constexpr std::size_t kSelectBlocks = 16;     // blocks at most (each has its own bucket counts)
constexpr std::size_t kLinearCountAtMost = 4; // a bucket with only this many bounds is counted directly

// Answers `queries` about the multiset given by source(i, key), which for each i in [0, n) sets
// key and returns true when element i belongs to it: `count` keys, all in [lo, hi].
// Precondition: each kSelect rank is < count.
template <class Source>
void answer_key_queries(std::size_t n, const Source& source, std::uint64_t lo, std::uint64_t hi, std::size_t count,
                        std::vector<KeyQuery>& queries) {
  std::vector<std::size_t> open;  // queries that need a look at the keys
  for (std::size_t j = 0; j < queries.size(); ++j) {
    KeyQuery& q = queries[j];
    if (q.kind == KeyQuery::kAtMost && (q.arg < lo || q.arg >= hi)) {
      q.answer = q.arg < lo ? 0 : count;
    } else if (lo == hi) {
      q.answer = lo;  // a select among equal keys (an at-most bound is always settled above)
    } else {
      open.push_back(j);
    }
  }
  if (open.empty()) return;
  if (count <= kSortBelow) {
    std::vector<std::uint64_t> keys;
    keys.reserve(count);
    for (std::size_t i = 0; i < n; ++i) {
      std::uint64_t k;
      if (source(i, k)) keys.push_back(k);
    }
    std::sort(keys.begin(), keys.end());
    for (const std::size_t j : open) {
      KeyQuery& q = queries[j];
      q.answer = q.kind == KeyQuery::kSelect
                     ? keys[q.arg]
                     : static_cast<std::uint64_t>(std::upper_bound(keys.begin(), keys.end(), q.arg) - keys.begin());
    }
    return;
  }

  // Buckets of 2^shift consecutive keys from lo: at most 2^bits of them, ~4 keys a bucket when
  // that is fewer. Each level divides the key range by 2^bits (>= 16), so at most 16 levels.
  const int bits = std::clamp(bit_width(count) - 2, 4, 16);
  const int shift = std::max(0, bit_width(hi - lo) - bits);
  const std::size_t buckets = static_cast<std::size_t>((hi - lo) >> shift) + 1;
  const auto bucket_of = [lo, shift](std::uint64_t k) { return static_cast<std::size_t>((k - lo) >> shift); };
  std::size_t n_blocks = std::clamp<std::size_t>(n / kSelectBlock, 1, kSelectBlocks);
  n_blocks = std::max<std::size_t>(n_blocks, (n >> 31) + 1);  // 32-bit counts per block
  const std::size_t block = (n + n_blocks - 1) / n_blocks;
  std::vector<std::uint32_t> counts(n_blocks * buckets, 0);
  tbb::parallel_for(std::size_t{0}, n_blocks, [&](std::size_t b) {
    std::uint32_t* c = counts.data() + b * buckets;
    for (std::size_t i = b * block; i < std::min(n, (b + 1) * block); ++i) {
      std::uint64_t k;
      if (source(i, k)) ++c[bucket_of(k)];
    }
  });
  std::vector<std::size_t> below(buckets + 1, 0);  // below[d]: keys in buckets before d
  for (std::size_t d = 0; d < buckets; ++d) {
    std::size_t in = 0;
    for (std::size_t b = 0; b < n_blocks; ++b) in += counts[b * buckets + d];
    below[d + 1] = below[d] + in;
  }

  // Each open query goes to its bucket; each bucket holding one becomes a job.
  std::vector<std::uint32_t> job_of(buckets, 0);  // job + 1, or 0
  std::vector<std::size_t> job_bucket;
  std::vector<std::vector<KeyQuery>> job_queries;
  std::vector<std::vector<std::size_t>> job_origin;  // index in `queries` of each job query
  for (const std::size_t j : open) {
    KeyQuery& q = queries[j];
    std::size_t d;
    KeyQuery sub = q;
    if (q.kind == KeyQuery::kSelect) {
      // The first bucket with more than arg keys up to its end holds rank arg.
      d = static_cast<std::size_t>(std::upper_bound(below.begin() + 1, below.end(), q.arg) - (below.begin() + 1));
      sub.arg = q.arg - below[d];
      q.answer = 0;
    } else {
      d = bucket_of(q.arg);
      q.answer = below[d];
      if (below[d + 1] == below[d]) continue;  // an empty bucket adds nothing
    }
    if (job_of[d] == 0) {
      job_bucket.push_back(d);
      job_queries.emplace_back();
      job_origin.emplace_back();
      job_of[d] = static_cast<std::uint32_t>(job_bucket.size());
    }
    job_queries[job_of[d] - 1].push_back(sub);
    job_origin[job_of[d] - 1].push_back(j);
  }
  const std::size_t jobs = job_bucket.size();
  if (jobs == 0) return;

  // Gather the keys of the jobs' buckets, each block at its own offsets (from the counts).
  std::vector<std::vector<std::uint64_t>> gathered(jobs);
  std::vector<std::uint64_t*> out(jobs);
  std::vector<std::size_t> cursor(n_blocks * jobs);
  for (std::size_t t = 0; t < jobs; ++t) {
    const std::size_t d = job_bucket[t];
    resize_prepared(gathered[t], below[d + 1] - below[d]);
    out[t] = gathered[t].data();
    std::size_t offset = 0;
    for (std::size_t b = 0; b < n_blocks; ++b) {
      cursor[b * jobs + t] = offset;
      offset += counts[b * buckets + d];
    }
  }
  tbb::parallel_for(std::size_t{0}, n_blocks, [&](std::size_t b) {
    std::size_t* next = cursor.data() + b * jobs;
    for (std::size_t i = b * block; i < std::min(n, (b + 1) * block); ++i) {
      std::uint64_t k;
      if (!source(i, k)) continue;
      const std::uint32_t t = job_of[bucket_of(k)];
      if (t != 0) out[t - 1][next[t - 1]++] = k;
    }
  });

  tbb::parallel_for(std::size_t{0}, jobs, [&](std::size_t t) {
    const std::vector<std::uint64_t>& keys = gathered[t];
    std::vector<KeyQuery>& sub = job_queries[t];
    const bool selects =
        std::any_of(sub.begin(), sub.end(), [](const KeyQuery& q) { return q.kind == KeyQuery::kSelect; });
    if (!selects && sub.size() <= kLinearCountAtMost) {
      for (KeyQuery& q : sub) {
        q.answer = static_cast<std::uint64_t>(
            std::count_if(keys.begin(), keys.end(), [&](std::uint64_t k) { return k <= q.arg; }));
      }
    } else {
      const auto [mn, mx] = std::minmax_element(keys.begin(), keys.end());
      answer_key_queries(keys.size(), KeyArray{keys.data()}, *mn, *mx, keys.size(), sub);
    }
  });
  for (std::size_t t = 0; t < jobs; ++t) {
    for (std::size_t s = 0; s < job_queries[t].size(); ++s) queries[job_origin[t][s]].answer += job_queries[t][s].answer;
  }
}

// ---------------------------------------------------------------------------------------------
// Hazen quantiles.

// Where p falls among m positions position_of(0) < ... < position_of(m - 1): the quantile is
// x[lo] + t (x[hi] - x[lo]), or x[lo] when lo == hi (p at or beyond an end).
struct Bracket {
  std::size_t lo = 0, hi = 0;
  double t = 0;
};

template <class Position>
Bracket hazen_bracket(double p, std::size_t m, const Position& position_of) {
  if (p <= position_of(0)) return {0, 0, 0.0};
  if (p >= position_of(m - 1)) return {m - 1, m - 1, 0.0};
  // k: the first position above p, so position[k-1] <= p < position[k] (upper_bound).
  std::size_t lo = 0, hi = m;
  while (lo < hi) {
    const std::size_t mid = lo + (hi - lo) / 2;
    if (p < position_of(mid)) {
      hi = mid;
    } else {
      lo = mid + 1;
    }
  }
  const std::size_t k = lo;
  const double span = position_of(k) - position_of(k - 1);
  return {k - 1, k, span > 0 ? (p - position_of(k - 1)) / span : 0.0};
}

double interpolate(const Bracket& b, double x_lo, double x_hi) {
  return b.lo == b.hi ? x_lo : x_lo + b.t * (x_hi - x_lo);
}

constexpr std::array<double, 7> kSummaryPs = {0.05, 0.25, 0.5, 0.75, 0.90, 0.95, 0.99};

void set_order_statistics(ValueSummary& s, double min, double max, const std::array<double, 7>& q) {
  s.min = min;
  s.max = max;
  s.p05 = q[0];
  s.p25 = q[1];
  s.median = q[2];
  s.p75 = q[3];
  s.p90 = q[4];
  s.p95 = q[5];
  s.p99 = q[6];
}

// Unit weights: none given, or every weight 0 or 1 (as for the included points of a scan), and
// no value equal to -0. Their quantiles are order statistics of the positive-weight values with
// positions (k + 1 - 0.5) / n, which is what the general formula gives, since compensated sums of
// ones are exact integers; ties are equal bits, so their order is invisible. -0 takes the general
// path: a pair sort orders -0 and +0 by index, bit keys would not.
bool unit_weights(const Eigen::Ref<const Eigen::VectorXd>& values, const Eigen::VectorXd* weights) {
  const Eigen::Index n = values.size();
  return first_bad_index(n, [&](Eigen::Index i) {
           return (weights && (*weights)[i] != 0 && (*weights)[i] != 1) || (values[i] == 0 && std::signbit(values[i]));
         }) == n;
}

// A unit-weight sample, answered by radix select on its order keys: count, min and max from
// one pass, then any set of ranks and bounds from one select.
class UnitSample {
 public:
  UnitSample(const Eigen::Ref<const Eigen::VectorXd>& values, const Eigen::VectorXd* mask)
      : x_(values.data()), mask_(mask) {
    struct Range {
      std::size_t count = 0;
      std::uint64_t lo = ~std::uint64_t{0}, hi = 0;
    };
    const Range r = tbb::parallel_reduce(
        tbb::blocked_range<Eigen::Index>(0, values.size(), kSumBlock), Range{},
        [&](const tbb::blocked_range<Eigen::Index>& block, Range acc) {
          for (Eigen::Index i = block.begin(); i < block.end(); ++i) {
            if (mask && !((*mask)[i] > 0)) continue;
            const std::uint64_t k = order_key(values[i]);
            ++acc.count;
            acc.lo = std::min(acc.lo, k);
            acc.hi = std::max(acc.hi, k);
          }
          return acc;
        },
        [](Range a, const Range& b) {
          a.count += b.count;
          a.lo = std::min(a.lo, b.lo);
          a.hi = std::max(a.hi, b.hi);
          return a;
        });
    n_ = static_cast<std::size_t>(values.size());
    count_ = r.count;
    lo_ = r.lo;
    hi_ = r.hi;
  }

  std::size_t count() const { return count_; }
  double total_weight() const { return static_cast<double>(count_); }
  double min() const { return from_order_key(lo_); }  // count() > 0
  double max() const { return from_order_key(hi_); }

  Bracket bracket(double p) const {
    const double n = total_weight();
    return hazen_bracket(p, count_, [n](std::size_t k) { return (static_cast<double>(k + 1) - 0.5) / n; });
  }

  void answer(std::vector<KeyQuery>& queries) const {
    const double* x = x_;
    const double* mask = mask_ ? mask_->data() : nullptr;
    answer_key_queries(
        n_,
        [x, mask](std::size_t i, std::uint64_t& k) {
          if (mask && !(mask[i] > 0)) return false;
          k = order_key(x[i]);
          return true;
        },
        lo_, hi_, count_, queries);
  }

 private:
  const double* x_;  // the caller's values (a Ref: contiguous) and 0/1 mask outlive the sample
  const Eigen::VectorXd* mask_;
  std::size_t n_ = 0, count_ = 0;
  std::uint64_t lo_ = 0, hi_ = 0;
};

// The questions one statistic asks of a unit sample, answered together by one select.
class OrderQuestions {
 public:
  explicit OrderQuestions(const UnitSample& sample) : sample_(sample) {}

  // Index of a question for quantile_value().
  std::size_t quantile(double p) {
    brackets_.push_back(sample_.bracket(p));
    quantile_at_.push_back(queries_.size());
    queries_.push_back({KeyQuery::kSelect, brackets_.back().lo});
    queries_.push_back({KeyQuery::kSelect, brackets_.back().hi});
    return brackets_.size() - 1;
  }
  // Index of a question for count(): the number of values <= x (x not -0).
  std::size_t at_most(double x) { return at_most_key(order_key(x)); }
  std::size_t at_most_key(std::uint64_t k) {
    counts_.push_back(queries_.size());
    queries_.push_back({KeyQuery::kAtMost, k});
    return counts_.size() - 1;
  }

  void answer() { sample_.answer(queries_); }

  double quantile_value(std::size_t j) const {
    const std::size_t q = quantile_at_[j];
    return interpolate(brackets_[j], from_order_key(queries_[q].answer), from_order_key(queries_[q + 1].answer));
  }
  std::size_t count(std::size_t j) const { return static_cast<std::size_t>(queries_[counts_[j]].answer); }

 private:
  const UnitSample& sample_;
  std::vector<Bracket> brackets_;
  std::vector<std::size_t> quantile_at_;  // index in queries_ of each quantile's pair
  std::vector<KeyQuery> queries_;
  std::vector<std::size_t> counts_;  // index in queries_ of each count question
};

// The general path: values with positive weight, sorted, with Hazen plotting positions.
struct WeightedSample {
  std::vector<double> x, position;
  double total_weight = 0;

  WeightedSample(const Eigen::Ref<const Eigen::VectorXd>& values, const Eigen::VectorXd* weights) {
    const Eigen::Index n = values.size();
    // Sorting (value, index) pairs is the stable sort by value (ties keep index order, which
    // fixes the plotting positions of tied weighted values), and unlike an indirect
    // std::stable_sort it runs in parallel.
    std::vector<std::pair<double, Eigen::Index>> sorted;
    sorted.reserve(static_cast<std::size_t>(n));
    prepare_for_writing(sorted.data(), static_cast<std::size_t>(n) * sizeof(sorted[0]));
    for (Eigen::Index i = 0; i < n; ++i) {
      if (!weights || (*weights)[i] > 0) sorted.emplace_back(values[i], i);
    }
    tbb::parallel_sort(sorted.begin(), sorted.end());
    CompensatedSum total;
    for (const auto& [value, i] : sorted) total.add(weights ? (*weights)[i] : 1.0);
    total_weight = total.value();
    resize_prepared(x, sorted.size());
    resize_prepared(position, sorted.size());
    CompensatedSum cumulative;
    for (std::size_t k = 0; k < sorted.size(); ++k) {
      const double w = weights ? (*weights)[sorted[k].second] : 1.0;
      cumulative.add(w);
      x[k] = sorted[k].first;
      position[k] = (cumulative.value() - 0.5 * w) / total_weight;
    }
  }

  double quantile(double p) const {
    if (x.empty()) return 0;
    const Bracket b = hazen_bracket(p, x.size(), [this](std::size_t k) { return position[k]; });
    return interpolate(b, x[b.lo], x[b.hi]);
  }
};

// Moments of the positive-weight values (count and W from the caller's sample); zeros when the
// sample is empty or weighs nothing.
ValueSummary moments(const Eigen::Ref<const Eigen::VectorXd>& values, const Eigen::VectorXd* weights,
                     std::size_t count, double total_weight) {
  ValueSummary s;
  s.count = static_cast<std::int64_t>(count);
  if (s.count == 0 || !(total_weight > 0)) return ValueSummary{};
  s.total_weight = total_weight;
  // Without weights the terms are the same bits (1 * x = x), without a test per value.
  const double* x = values.data();
  const auto [sum, sum_sq] =
      weights ? block_sums<2>(values.size(),
                              [&](Eigen::Index i, const auto& add) {
                                const double w = (*weights)[i];
                                if (w <= 0) return;
                                add(0, w * x[i]);
                                add(1, w * x[i] * x[i]);
                              })
              : block_sums<2>(values.size(), [x](Eigen::Index i, const auto& add) {
                  add(0, x[i]);
                  add(1, x[i] * x[i]);
                });
  s.mean = sum / s.total_weight;
  s.rms = std::sqrt(std::max(0.0, sum_sq / s.total_weight));
  // Second pass around the mean: the one-pass formula E[x²] − mean² cancels badly.
  const double mean = s.mean;
  const double deviation_sq =
      weights ? block_sums<1>(values.size(),
                              [&](Eigen::Index i, const auto& add) {
                                const double w = (*weights)[i];
                                if (w <= 0) return;
                                add(0, w * (x[i] - mean) * (x[i] - mean));
                              })[0]
              : block_sums<1>(values.size(), [x, mean](Eigen::Index i, const auto& add) {
                  add(0, (x[i] - mean) * (x[i] - mean));
                })[0];
  s.sd = std::sqrt(std::max(0.0, deviation_sq / s.total_weight));
  return s;
}

ValueSummary summarize_weighted(const Eigen::Ref<const Eigen::VectorXd>& values, const Eigen::VectorXd* weights,
                                const WeightedSample& sorted) {
  ValueSummary s = moments(values, weights, sorted.x.size(), sorted.total_weight);
  if (s.count == 0) return s;
  std::array<double, 7> q{};
  for (std::size_t j = 0; j < q.size(); ++j) q[j] = sorted.quantile(kSummaryPs[j]);
  set_order_statistics(s, sorted.x.front(), sorted.x.back(), q);
  return s;
}

// The unit-sample summary but its quantiles, which it adds to `questions` (with whatever else
// the caller asks) for finish_unit_summary() after questions.answer().
ValueSummary summarize_unit(const Eigen::Ref<const Eigen::VectorXd>& values, const Eigen::VectorXd* mask,
                            const UnitSample& sample, OrderQuestions& questions) {
  ValueSummary s = moments(values, mask, sample.count(), sample.total_weight());
  if (s.count == 0) return s;
  s.min = sample.min();
  s.max = sample.max();
  for (const double p : kSummaryPs) questions.quantile(p);
  return s;
}

// The summary's quantiles, after questions.answer().
void finish_unit_summary(ValueSummary& s, const OrderQuestions& questions) {
  if (s.count == 0) return;
  std::array<double, 7> q{};
  for (std::size_t j = 0; j < q.size(); ++j) q[j] = questions.quantile_value(j);
  set_order_statistics(s, s.min, s.max, q);
}

std::vector<double> sample_quantiles(const Eigen::Ref<const Eigen::VectorXd>& values, const std::vector<double>& ps,
                                     const Eigen::VectorXd* weights) {
  if (!unit_weights(values, weights)) {
    const WeightedSample sorted(values, weights);
    std::vector<double> out;
    out.reserve(ps.size());
    for (const double p : ps) out.push_back(sorted.quantile(p));
    return out;
  }
  const UnitSample sample(values, weights);
  if (sample.count() == 0) return std::vector<double>(ps.size(), 0.0);
  OrderQuestions questions(sample);
  for (const double p : ps) questions.quantile(p);
  questions.answer();
  std::vector<double> out;
  out.reserve(ps.size());
  for (std::size_t j = 0; j < ps.size(); ++j) out.push_back(questions.quantile_value(j));
  return out;
}

}  // namespace

double quantile(const Eigen::Ref<const Eigen::VectorXd>& values, double p, const Eigen::VectorXd* weights) {
  if (!(p >= 0 && p <= 1)) throw InvalidInput("metrics::quantile: p must be in [0, 1], got " + std::to_string(p));
  check_sample(values, weights, "metrics::quantile");
  return sample_quantiles(values, {p}, weights)[0];
}

std::vector<double> quantiles(const Eigen::Ref<const Eigen::VectorXd>& values, const std::vector<double>& ps,
                              const Eigen::VectorXd* weights) {
  for (const double p : ps)
    if (!(p >= 0 && p <= 1)) throw InvalidInput("metrics::quantiles: p must be in [0, 1], got " + std::to_string(p));
  check_sample(values, weights, "metrics::quantiles");
  return sample_quantiles(values, ps, weights);
}

ValueSummary summarize(const Eigen::Ref<const Eigen::VectorXd>& values, const Eigen::VectorXd* weights) {
  check_sample(values, weights, "metrics::summarize");
  if (!unit_weights(values, weights)) return summarize_weighted(values, weights, WeightedSample(values, weights));
  const UnitSample sample(values, weights);
  OrderQuestions questions(sample);
  ValueSummary s = summarize_unit(values, weights, sample, questions);
  if (s.count == 0) return s;
  questions.answer();
  finish_unit_summary(s, questions);
  return s;
}

DistanceStatistics distance_statistics(const Eigen::Ref<const Eigen::VectorXd>& distances_mm,
                                       const Eigen::VectorXd* signed_mm, const Eigen::VectorXd* weights,
                                       const DistanceStatisticsOptions& options) {
  const char* what = "metrics::distance_statistics";
  check_sample(distances_mm, weights, what);
  const Eigen::Index negative = first_bad_index(distances_mm.size(), [&](Eigen::Index i) { return distances_mm[i] < 0; });
  if (negative < distances_mm.size()) {
    throw InvalidInput(std::string(what) + ": distance " + std::to_string(negative) + " is negative (" +
                       std::to_string(distances_mm[negative]) + " mm); pass signed values separately");
  }
  if (signed_mm && signed_mm->size() != distances_mm.size()) {
    throw InvalidInput(std::string(what) + ": " + std::to_string(signed_mm->size()) + " signed values for " +
                       std::to_string(distances_mm.size()) + " distances");
  }
  if (options.max_distance_mm && !(*options.max_distance_mm >= 0)) {
    throw InvalidInput("DistanceStatisticsOptions::max_distance_mm must be >= 0, got " +
                       std::to_string(*options.max_distance_mm));
  }
  if (options.histogram_bins < 1 || options.histogram_bins > 100000) {
    throw InvalidInput("DistanceStatisticsOptions::histogram_bins must be in [1, 100000], got " +
                       std::to_string(options.histogram_bins));
  }
  if (options.histogram_max_mm && !(*options.histogram_max_mm > 0)) {
    throw InvalidInput("DistanceStatisticsOptions::histogram_max_mm must be > 0, got " +
                       std::to_string(*options.histogram_max_mm));
  }
  for (double t : options.tolerances_mm) {
    if (!(t > 0) || !std::isfinite(t)) {
      throw InvalidInput("DistanceStatisticsOptions::tolerances_mm must all be > 0, got " + std::to_string(t));
    }
  }

  const Eigen::Index n = distances_mm.size();
  // Included weights: the caller's weights with outliers (beyond the cut-off) zeroed; without
  // weights and with nothing cut off, none (all ones: the same sums, without 8 bytes a value
  // of fresh memory).
  DistanceStatistics stats;
  stats.max_distance_mm = options.max_distance_mm;
  // Sum 2 counts the excluded points: sums of ones are exact integers. Without weights all
  // three are counts, taken as integers (the same numbers: n < 2^53).
  double all_weight = 0, excluded_weight = 0;
  if (weights) {
    const auto sums = block_sums<3>(n, [&](Eigen::Index i, const auto& add) {
      const double w = (*weights)[i];
      add(0, w);
      if (options.max_distance_mm && distances_mm[i] > *options.max_distance_mm) {
        add(1, w);
        add(2, 1.0);
      }
    });
    all_weight = sums[0];
    excluded_weight = sums[1];
    stats.n_excluded = static_cast<std::int64_t>(sums[2]);
  } else {
    if (options.max_distance_mm) {
      const double cut = *options.max_distance_mm;
      stats.n_excluded = count_where(n, [&](Eigen::Index i) { return distances_mm[i] > cut; });
    }
    all_weight = static_cast<double>(n);
    excluded_weight = static_cast<double>(stats.n_excluded);
  }
  Eigen::VectorXd included_storage;
  const Eigen::VectorXd* included = weights;
  if (weights || stats.n_excluded > 0) {
    included_storage.resize(n);
    prepare_for_writing(included_storage.data(), static_cast<std::size_t>(n) * sizeof(double));
    tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, n, kSumBlock), [&](const tbb::blocked_range<Eigen::Index>& r) {
      for (Eigen::Index i = r.begin(); i < r.end(); ++i) {
        const bool cut = options.max_distance_mm && distances_mm[i] > *options.max_distance_mm;
        included_storage[i] = cut ? 0.0 : (weights ? (*weights)[i] : 1.0);
      }
    });
    included = &included_storage;
  }
  auto weight = [&](Eigen::Index i) { return included ? (*included)[i] : 1.0; };
  stats.excluded_weight_fraction = all_weight > 0 ? excluded_weight / all_weight : 0.0;
  // Unit weights answer every order question (quantiles, shares, histogram) from one radix
  // select; others sort (value, index) pairs.
  const bool unit = unit_weights(distances_mm, included);
  std::optional<UnitSample> unit_sample;
  std::optional<OrderQuestions> questions;
  std::optional<WeightedSample> weighted;
  if (unit) {
    unit_sample.emplace(distances_mm, included);
    questions.emplace(*unit_sample);
    stats.summary = summarize_unit(distances_mm, included, *unit_sample, *questions);
  } else {
    weighted.emplace(distances_mm, included);
    stats.summary = summarize_weighted(distances_mm, included, *weighted);
  }
  const double W = stats.summary.total_weight;

  if (signed_mm && included) {
    const auto [n_signed, signed_weight, signed_sum] = block_sums<3>(n, [&](Eigen::Index i, const auto& add) {
      if (weight(i) <= 0 || std::isnan((*signed_mm)[i])) return;
      add(0, 1.0);
      add(1, weight(i));
      add(2, weight(i) * (*signed_mm)[i]);
    });
    stats.n_signed = static_cast<std::int64_t>(n_signed);
    if (stats.n_signed > 0 && signed_weight > 0) {
      const double mean = signed_sum / signed_weight;
      const double deviation_sq = block_sums<1>(n, [&](Eigen::Index i, const auto& add) {
        if (weight(i) <= 0 || std::isnan((*signed_mm)[i])) return;
        const double d = (*signed_mm)[i] - mean;
        add(0, weight(i) * d * d);
      })[0];
      stats.mean_signed_mm = mean;
      stats.sd_signed_mm = std::sqrt(deviation_sq / signed_weight);
    }
  } else if (signed_mm) {
    // Every weight 1: the count and the weight are the same integer, and the terms the same
    // bits (1 * s = s), without a test per value.
    const double* sv = signed_mm->data();
    stats.n_signed = count_where(n, [sv](Eigen::Index i) { return !std::isnan(sv[i]); });
    const double signed_weight = static_cast<double>(stats.n_signed);
    if (stats.n_signed > 0) {
      const double mean = block_sums<1>(n, [sv](Eigen::Index i, const auto& add) {
                            if (!std::isnan(sv[i])) add(0, sv[i]);
                          })[0] /
                          signed_weight;
      const double deviation_sq = block_sums<1>(n, [sv, mean](Eigen::Index i, const auto& add) {
        if (std::isnan(sv[i])) return;
        const double d = sv[i] - mean;
        add(0, d * d);
      })[0];
      stats.mean_signed_mm = mean;
      stats.sd_signed_mm = std::sqrt(deviation_sq / signed_weight);
    }
  }

  stats.tolerances_mm = options.tolerances_mm;
  const int bins = options.histogram_bins;
  const double top = options.histogram_max_mm.value_or(stats.summary.count > 0 && stats.summary.max > 0
                                                           ? stats.summary.max
                                                           : 1.0);
  Histogram& h = stats.histogram;
  h.edges_mm.resize(static_cast<std::size_t>(bins) + 1);
  for (int b = 0; b <= bins; ++b) h.edges_mm[static_cast<std::size_t>(b)] = top * b / bins;
  h.counts.assign(static_cast<std::size_t>(bins), 0);
  h.weight_fractions.assign(static_cast<std::size_t>(bins), 0.0);
  auto bin_of = [&](double d) {
    const auto b = static_cast<std::size_t>(std::floor(d / top * bins));
    return std::min(b, static_cast<std::size_t>(bins) - 1);  // the last bin is closed on the right
  };

  if (unit) {
    if (stats.summary.count == 0) {
      stats.share_within.assign(options.tolerances_mm.size(), 0.0);
      return stats;
    }
    // Counts are exact integers, and so are compensated sums of ones: the shares are the same
    // bits as the weighted path's. d <= t is key(d) <= key(t): no value is -0.
    std::vector<std::size_t> within;
    for (const double t : options.tolerances_mm) within.push_back(questions->at_most(t));
    // bin_of is monotone in d (each rounding step is), so the values in bins 0..b are those up
    // to the largest double u_b <= top with bin_of(u_b) <= b (u_b = top for the last bin), found
    // by bisection on the keys of [0, top], all of which are finite doubles >= 0.
    std::vector<std::size_t> up_to_bin;
    for (std::size_t b = 0; b < static_cast<std::size_t>(bins); ++b) {
      std::uint64_t lo = order_key(0.0), hi = order_key(top);  // bin_of(0) = 0 <= b
      if (bin_of(top) > b) {
        while (hi - lo > 1) {
          const std::uint64_t mid = lo + (hi - lo) / 2;
          (bin_of(from_order_key(mid)) <= b ? lo : hi) = mid;
        }
        hi = lo;
      }
      up_to_bin.push_back(questions->at_most_key(hi));
    }
    questions->answer();
    finish_unit_summary(stats.summary, *questions);
    for (const std::size_t j : within) stats.share_within.push_back(static_cast<double>(questions->count(j)) / W);
    std::size_t previous = 0;
    for (std::size_t b = 0; b < static_cast<std::size_t>(bins); ++b) {
      const std::size_t cumulative = questions->count(up_to_bin[b]);
      h.counts[b] = static_cast<std::int64_t>(cumulative - previous);
      h.weight_fractions[b] = static_cast<double>(h.counts[b]) / W;
      previous = cumulative;
    }
    return stats;
  }

  for (double t : options.tolerances_mm) {
    CompensatedSum within;
    for (Eigen::Index i = 0; i < n; ++i) {
      if (weight(i) > 0 && distances_mm[i] <= t) within.add(weight(i));
    }
    stats.share_within.push_back(W > 0 ? within.value() / W : 0.0);
  }
  std::vector<CompensatedSum> bin_weight(static_cast<std::size_t>(bins));
  for (Eigen::Index i = 0; i < n; ++i) {
    if (weight(i) <= 0 || distances_mm[i] > top) continue;
    const std::size_t b = bin_of(distances_mm[i]);
    ++h.counts[b];
    bin_weight[b].add(weight(i));
  }
  for (std::size_t b = 0; b < bin_weight.size(); ++b) h.weight_fractions[b] = W > 0 ? bin_weight[b].value() / W : 0.0;
  return stats;
}

}  // namespace osteon::metrics
