// The long-format agreement CSV: sample,measurement,method,value[,trial] in any column order.
#include "osteon/agreement/agreement.h"

#include "osteon/core/atomic_file.h"
#include "osteon/core/csv.h"
#include "osteon/core/error.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <map>
#include <string>
#include <system_error>
#include <tuple>

namespace osteon::agreement {
namespace {


std::string lower(std::string s) {
    std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    return s;
}

bool parse_number(const std::string& text, double& value) {
    const char* begin = text.data();
    const char* end = begin + text.size();
    if (begin != end && *begin == '+') ++begin;  // from_chars rejects a leading '+'
    const auto [ptr, ec] = std::from_chars(begin, end, value);
    return ec == std::errc() && ptr == end;
}

enum Column { kSample, kMeasurement, kMethod, kValue, kTrial, kColumns };
constexpr std::array<const char*, kColumns> kNames = {"sample", "measurement", "method", "value", "trial"};

}  // namespace

AgreementTable parse_agreement_csv(std::string_view text, const std::string& path) {
    if (text.size() >= 3 && text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);
    AgreementTable out;
    out.path = path;
    std::array<int, kColumns> index;
    index.fill(-1);
    std::size_t n_fields = 0;
    bool header_seen = false;
    // (sample, measurement, method, trial) -> line of its first row, to name both duplicates.
    std::map<std::tuple<std::string, std::string, std::string, std::string>, std::int64_t> seen;
    for_each_csv_record(text, path, [&](std::int64_t line_number, const std::vector<std::string>& fields) {
        if (!header_seen) {
            header_seen = true;
            n_fields = fields.size();
            std::vector<std::string> ignored;
            for (std::size_t c = 0; c < fields.size(); ++c) {
                const std::string name = lower(fields[c]);
                const auto it = std::find(kNames.begin(), kNames.end(), name);
                if (it == kNames.end()) {
                    ignored.push_back(fields[c]);
                    continue;
                }
                const auto col = static_cast<std::size_t>(it - kNames.begin());
                if (index[col] >= 0) {
                    throw FileError::at_line(path, line_number, "header names column '" + name + "' twice");
                }
                index[col] = static_cast<int>(c);
            }
            std::string missing;
            for (int col = 0; col < kTrial; ++col) {
                if (index[static_cast<std::size_t>(col)] < 0) missing += (missing.empty() ? "" : ", ") + std::string(kNames[static_cast<std::size_t>(col)]);
            }
            if (!missing.empty()) {
                throw FileError::at_line(path, line_number,
                                         "header lacks column(s) " + missing +
                                             " (expected sample,measurement,method,value and optionally trial, any order)");
            }
            out.has_trial = index[kTrial] >= 0;
            if (!ignored.empty()) {
                std::string list;
                for (const auto& s : ignored) list += (list.empty() ? "'" : ", '") + s + "'";
                out.diagnostics.push_back({"agree.ignored_columns", path + ": ignored column(s) " + list});
            }
            return;
        }
        if (fields.size() != n_fields) {
            throw FileError::at_line(path, line_number,
                                     "expected " + std::to_string(n_fields) + " fields as in the header, found " +
                                         std::to_string(fields.size()));
        }
        Observation o;
        o.line = line_number;
        o.sample = fields[static_cast<std::size_t>(index[kSample])];
        o.measurement = fields[static_cast<std::size_t>(index[kMeasurement])];
        o.method = fields[static_cast<std::size_t>(index[kMethod])];
        if (out.has_trial) o.trial = fields[static_cast<std::size_t>(index[kTrial])];
        for (int col : {kSample, kMeasurement, kMethod, kTrial}) {
            if (col == kTrial && !out.has_trial) continue;
            if (fields[static_cast<std::size_t>(index[static_cast<std::size_t>(col)])].empty()) {
                throw FileError::at_line(path, line_number, std::string("empty ") + kNames[static_cast<std::size_t>(col)]);
            }
        }
        const std::string& value = fields[static_cast<std::size_t>(index[kValue])];
        if (value.empty()) {
            throw FileError::at_line(path, line_number,
                                     "empty value for sample '" + o.sample + "', " + o.measurement + ", " + o.method +
                                         " (leave the row out when a value is missing)");
        }
        if (!parse_number(value, o.value)) {
            throw FileError::at_line(path, line_number, "value is not a number: '" + value + "'");
        }
        if (!std::isfinite(o.value)) {
            throw FileError::at_line(path, line_number, "value is not finite: '" + value + "'");
        }
        const auto key = std::make_tuple(o.sample, o.measurement, o.method, o.trial);
        const auto [it, inserted] = seen.emplace(key, line_number);
        if (!inserted) {
            throw FileError::at_line(path, line_number,
                                     "duplicate row: sample '" + o.sample + "', measurement '" + o.measurement +
                                         "', method '" + o.method + "'" +
                                         (out.has_trial ? ", trial '" + o.trial + "'" : std::string()) +
                                         " already given on line " + std::to_string(it->second) +
                                         (out.has_trial ? "" : " (add a trial column for repeated measurements)"));
        }
        out.rows.push_back(std::move(o));
    });
    if (!header_seen) {
        throw FileError(path, "", "is empty (expected a header sample,measurement,method,value[,trial])");
    }
    if (out.rows.empty()) throw FileError(path, "", "has a header but no data rows");
    return out;
}

AgreementTable read_agreement_csv(const std::string& path) { return parse_agreement_csv(read_file(path), path); }

}  // namespace osteon::agreement
