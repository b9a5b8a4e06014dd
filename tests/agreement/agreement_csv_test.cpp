// The long-format agreement CSV (errors name file, line and problem) and the per-measurement
// analysis built on it: method order, pairwise-complete samples, trials, intra-observer TEM.
#include "osteon/agreement/agreement.h"

#include "osteon/core/error.h"

#include <gtest/gtest.h>

#include <cmath>
#include <sstream>
#include <string>

namespace osteon::agreement {
namespace {

std::string error_of(const std::string& text) {
    try {
        parse_agreement_csv(text, "data.csv");
    } catch (const FileError& e) {
        return e.what();
    }
    return "";
}

bool has_code(const Diagnostics& d, const std::string& code) {
    for (const Diagnostic& x : d)
        if (x.code == code) return true;
    return false;
}

TEST(AgreementCsv, ColumnsInAnyOrderQuotedFieldsAndComments) {
    const std::string text =
        "\xEF\xBB\xBF# caliper vs digital\r\n"
        "Value,Method,Sample,Measurement,operator\r\n"
        "401.5,caliper,F01,\"max length, femur\",A\r\n"
        "\r\n"
        "+402.0,digital,F01,\"max length, femur\",A\r\n";
    const AgreementTable t = parse_agreement_csv(text, "data.csv");
    ASSERT_EQ(t.rows.size(), 2u);
    EXPECT_FALSE(t.has_trial);
    EXPECT_EQ(t.rows[0].measurement, "max length, femur");
    EXPECT_EQ(t.rows[1].method, "digital");
    EXPECT_DOUBLE_EQ(t.rows[1].value, 402.0);
    EXPECT_EQ(t.rows[1].line, 5);
    EXPECT_TRUE(has_code(t.diagnostics, "agree.ignored_columns"));
}

TEST(AgreementCsv, ErrorsNameFileLineAndProblem) {
    EXPECT_EQ(error_of("sample,method,value\nA,c,1\n"),
              "data.csv: line 1: header lacks column(s) measurement (expected "
              "sample,measurement,method,value and optionally trial, any order)");
    EXPECT_EQ(error_of("sample,measurement,method,value\nA,len,c,abc\n"),
              "data.csv: line 2: value is not a number: 'abc'");
    EXPECT_EQ(error_of("sample,measurement,method,value\nA,len,c,nan\n"), "data.csv: line 2: value is not finite: 'nan'");
    EXPECT_EQ(error_of("sample,measurement,method,value\nA,len,c,1\nA,len,c,2\n"),
              "data.csv: line 3: duplicate row: sample 'A', measurement 'len', method 'c' already given on line 2 "
              "(add a trial column for repeated measurements)");
    EXPECT_EQ(error_of("sample,measurement,method,value,trial\nA,len,c,1,1\nA,len,c,2,1\n"),
              "data.csv: line 3: duplicate row: sample 'A', measurement 'len', method 'c', trial '1' already given on "
              "line 2");
    EXPECT_EQ(error_of("sample,measurement,method,value\nA,len,c\n"),
              "data.csv: line 2: expected 4 fields as in the header, found 3");
    EXPECT_EQ(error_of("sample,measurement,method,value\n,len,c,1\n"), "data.csv: line 2: empty sample");
    EXPECT_EQ(error_of("sample,measurement,method,value\nA,len,c,\n"),
              "data.csv: line 2: empty value for sample 'A', len, c (leave the row out when a value is missing)");
    EXPECT_EQ(error_of("sample,measurement,method,value\nA,\"len,c,1\n"), "data.csv: line 2: unterminated quoted field");
    EXPECT_EQ(error_of(""), "data.csv: is empty (expected a header sample,measurement,method,value[,trial])");
    EXPECT_EQ(error_of("sample,measurement,method,value\n"), "data.csv: has a header but no data rows");
    EXPECT_EQ(error_of("sample,measurement,method,value,Value\nA,len,c,1,2\n"),
              "data.csv: line 1: header names column 'value' twice");
    EXPECT_THROW(read_agreement_csv("/nonexistent/agree.csv"), FileError);
}

// Bland & Altman (1986) Table 1 in long format: two meters, two readings each (trial 1, 2).
std::string pefr_long_csv() {
    const int w1[] = {494, 395, 516, 434, 476, 557, 413, 442, 650, 433, 417, 656, 267, 478, 178, 423, 427};
    const int w2[] = {490, 397, 512, 401, 470, 611, 415, 431, 638, 429, 420, 633, 275, 492, 165, 372, 421};
    const int m1[] = {512, 430, 520, 428, 500, 600, 364, 380, 658, 445, 432, 626, 260, 477, 259, 350, 451};
    const int m2[] = {525, 415, 508, 444, 500, 625, 460, 390, 642, 432, 420, 605, 227, 467, 268, 370, 443};
    std::ostringstream out;
    out << "sample,measurement,method,trial,value\n";
    for (int i = 0; i < 17; ++i) {
        const std::string s = "S" + std::to_string(i + 1);
        out << s << ",pefr,mini," << 1 << ',' << m1[i] << '\n';
        out << s << ",pefr,wright," << 1 << ',' << w1[i] << '\n';
        out << s << ",pefr,mini," << 2 << ',' << m2[i] << '\n';
        out << s << ",pefr,wright," << 2 << ',' << w2[i] << '\n';
    }
    return out.str();
}

TEST(AnalyzeAgreement, TrialsAreAveragedAndIntraObserverTemComputed) {
    const AgreementTable t = parse_agreement_csv(pefr_long_csv(), "pefr.csv");
    EXPECT_TRUE(t.has_trial);
    const AgreementResult r = analyze_agreement(t);
    ASSERT_EQ(r.measurements.size(), 1u);
    const MeasurementAgreement& m = r.measurements[0];
    EXPECT_EQ(m.methods, (std::vector<std::string>{"mini", "wright"}));  // file order
    EXPECT_EQ(m.n, 17);
    EXPECT_TRUE(m.repeated_trials);
    ASSERT_TRUE(m.pair.has_value());
    // Bias of the trial means (wright - mini): Σ(w1+w2-m1-m2)/(2·17).
    EXPECT_NEAR(m.pair->bias.value, (7656.0 + 7572.0 - 7692.0 - 7741.0) / 34.0, 1e-9);
    ASSERT_EQ(m.intra_observer.size(), 2u);
    // Wright: Σ(w1-w2)² = 7966 over 17 pairs -> sqrt(7966/34); mini Σ(m1-m2)² = 13479.
    EXPECT_EQ(m.intra_observer[1].method, "wright");
    EXPECT_EQ(m.intra_observer[1].n_samples, 17);
    EXPECT_EQ(m.intra_observer[1].min_trials, 2);
    EXPECT_NEAR(m.intra_observer[1].tem, std::sqrt(7966.0 / 34.0), 1e-9);
    EXPECT_NEAR(m.intra_observer[0].tem, std::sqrt(13479.0 / 34.0), 1e-9);
    EXPECT_NEAR(m.intra_observer[1].rtem_percent, std::sqrt(7966.0 / 34.0) / ((7656.0 + 7572.0) / 34.0) * 100, 1e-9);
    // Two methods: the ICC table is 17 x 2 and the inter-method TEM equals the pair TEM.
    EXPECT_EQ(m.icc.n_raters, 2);
    EXPECT_NEAR(m.tem, m.pair->tem, 1e-12);
}

TEST(AnalyzeAgreement, IncompleteSamplesAreDroppedAndReported) {
    const std::string text =
        "sample,measurement,method,value\n"
        "A,len,caliper,10\nA,len,digital,10.2\n"
        "B,len,caliper,20\nB,len,digital,19.9\n"
        "C,len,caliper,30\n"  // no digital value
        "D,len,caliper,40\nD,len,digital,40.3\n"
        "A,head,digital,45\n";  // one method only
    const AgreementResult r = analyze_agreement(parse_agreement_csv(text, "d.csv"));
    ASSERT_EQ(r.measurements.size(), 2u);
    const MeasurementAgreement& len = r.measurements[0];
    EXPECT_EQ(len.n, 3);
    ASSERT_EQ(len.dropped.size(), 1u);
    EXPECT_EQ(len.dropped[0].sample, "C");
    EXPECT_EQ(len.dropped[0].missing_methods, (std::vector<std::string>{"digital"}));
    EXPECT_TRUE(has_code(len.diagnostics, "agree.incomplete_samples"));
    EXPECT_NEAR(len.pair->bias.value, (0.2 - 0.1 + 0.3) / 3, 1e-12);
    const MeasurementAgreement& head = r.measurements[1];
    EXPECT_FALSE(head.pair.has_value());
    EXPECT_TRUE(has_code(head.diagnostics, "agree.single_method"));
}

TEST(AnalyzeAgreement, SeveralRatersGiveAllSixIccs) {
    // Shrout & Fleiss (1979) Table 2 as four raters in long format.
    const int sf[6][4] = {{9, 2, 5, 8}, {6, 1, 3, 2}, {8, 4, 6, 8}, {7, 1, 2, 6}, {10, 5, 6, 9}, {6, 2, 4, 7}};
    std::ostringstream out;
    out << "measurement,sample,method,value\n";
    for (int i = 0; i < 6; ++i)
        for (int j = 0; j < 4; ++j) out << "rating,T" << i << ",J" << j + 1 << ',' << sf[i][j] << '\n';
    const AgreementResult r = analyze_agreement(parse_agreement_csv(out.str(), "sf.csv"));
    ASSERT_EQ(r.measurements.size(), 1u);
    const MeasurementAgreement& m = r.measurements[0];
    EXPECT_FALSE(m.pair.has_value());
    EXPECT_EQ(m.methods.size(), 4u);
    EXPECT_NEAR(m.icc.icc_2_1.value, 0.290, 0.0005);
    EXPECT_NEAR(m.icc.icc_3_k.value, 0.909, 0.0005);
    EXPECT_TRUE(std::isfinite(m.tem));
}

TEST(AnalyzeAgreement, OptionsOutOfRangeThrow) {
    const AgreementTable t = parse_agreement_csv("sample,measurement,method,value\nA,l,c,1\nA,l,d,2\n", "x.csv");
    AgreementOptions o;
    o.pair.confidence = 0;
    EXPECT_THROW(analyze_agreement(t, o), InvalidInput);
    o.pair.confidence = 0.95;
    o.pair.loa_multiplier = 0;
    EXPECT_THROW(analyze_agreement(t, o), InvalidInput);
}

// The bundled fixture (the README tour's input) is Bland & Altman (1986), Lancet 327:307-310,
// Table 1: its first readings must reproduce the paper's worked example through the CSV path,
// p. 308-309: mean difference (Wright − mini Wright) -2.1 l/min, SD 38.8, limits (± 2 SD) -79.7
// to 75.5; "Precision of estimated limits of agreement": SE of the limits sqrt(3 s²/n) = 16.3,
// t(16) = 2.12, 95% CIs -114.3 to -45.1 and 40.9 to 110.1 l/min (from the rounded values,
// hence the 0.2 tolerance).
TEST(AnalyzeAgreement, BundledPefrFixtureReproducesBlandAltman1986) {
    const AgreementTable all = read_agreement_csv(std::string(OSTEON_FIXTURES_DIR) + "/agreement/pefr_bland_altman_1986.csv");
    ASSERT_TRUE(all.has_trial);
    ASSERT_EQ(all.rows.size(), 68u);
    AgreementTable first;
    first.path = all.path;
    double sum_wright = 0, sum_mini = 0;
    for (const Observation& o : all.rows) {
        if (o.trial != "1") continue;
        Observation copy = o;
        copy.trial.clear();
        first.rows.push_back(copy);
        (o.method == "wright" ? sum_wright : sum_mini) += o.value;
    }
    // Column sums of Table 1, first readings.
    EXPECT_EQ(sum_wright, 7656.0);
    EXPECT_EQ(sum_mini, 7692.0);
    AgreementOptions options;
    options.pair.loa_multiplier = 2.0;
    const AgreementResult r = analyze_agreement(first, options);
    ASSERT_EQ(r.measurements.size(), 1u);
    const MeasurementAgreement& m = r.measurements[0];
    ASSERT_TRUE(m.pair.has_value());
    EXPECT_EQ(m.n, 17);
    EXPECT_EQ(m.methods, (std::vector<std::string>{"mini_wright", "wright"}));
    EXPECT_NEAR(m.pair->bias.value, -2.1, 0.05);
    EXPECT_NEAR(m.pair->sd_difference, 38.8, 0.05);
    EXPECT_NEAR(m.pair->loa_lower.value, -79.7, 0.1);
    EXPECT_NEAR(m.pair->loa_upper.value, 75.5, 0.1);
    EXPECT_NEAR(m.pair->loa_lower.ci_low, -114.3, 0.2);
    EXPECT_NEAR(m.pair->loa_lower.ci_high, -45.1, 0.2);
    EXPECT_NEAR(m.pair->loa_upper.ci_low, 40.9, 0.2);
    EXPECT_NEAR(m.pair->loa_upper.ci_high, 110.1, 0.2);
}

}  // namespace
}  // namespace osteon::agreement
