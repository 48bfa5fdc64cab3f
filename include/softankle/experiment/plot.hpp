#pragma once
// Figures through gnuplot (Debian's gnuplot-nox, pngcairo terminal): the caller writes the data files, this runs a
// script. Outside the real-time path only.
#include <array>
#include <string>

namespace softankle::experiment {

/// Runs gnuplot on `script` (text). Returns false and fills *error when gnuplot is missing or fails.
bool run_gnuplot(const std::string& script, std::string* error);

/// The colours of a figure's series (controllers, groups), in order; the (i mod 8)-th for the i-th.
inline constexpr std::array<const char*, 8> kSeriesColour{"#1f77b4", "#d62728", "#2ca02c", "#9467bd",
                                                          "#ff7f0e", "#8c564b", "#e377c2", "#17becf"};

/// Quotes a path for a gnuplot string literal.
std::string gnuplot_quote(const std::string& path);

}  // namespace softankle::experiment
