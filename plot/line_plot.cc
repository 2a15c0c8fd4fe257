#include "plot/line_plot.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_format.h"

namespace dmask {
namespace {

// Colour-blind-safe (Okabe–Ito), as BGR.
const cv::Scalar kColours[] = {{178, 114, 0},   {0, 94, 213},  {115, 158, 0},
                               {167, 121, 204}, {0, 159, 230}, {233, 180, 86}};

// A round tick step (1, 2 or 5 × 10^k) giving about five ticks over `span`.
double NiceStep(double span) {
  const double raw = span / 5;
  const double power = std::pow(10.0, std::floor(std::log10(raw)));
  for (const double factor : {1.0, 2.0, 5.0}) {
    if (raw <= factor * power) return factor * power;
  }
  return 10 * power;
}

std::string Tick(double value, double step) {
  const int decimals = std::max(0, static_cast<int>(-std::floor(std::log10(step) + 1e-9)));
  return absl::StrFormat("%.*f", decimals, value);
}

}  // namespace

cv::Mat3b LinePlot(const std::vector<LineSeries>& series, const LinePlotOptions& options) {
  cv::Mat3b image(options.height, options.width, cv::Vec3b(255, 255, 255));
  const cv::Scalar ink(40, 40, 40), grid(225, 225, 225);
  const double inf = std::numeric_limits<double>::infinity();
  double x0 = inf, x1 = -inf, y0 = options.y_from_zero ? 0 : inf, y1 = -inf;
  for (const LineSeries& line : series) {
    for (size_t i = 0; i < std::min(line.x.size(), line.y.size()); ++i) {
      if (!std::isfinite(line.x[i]) || !std::isfinite(line.y[i])) continue;
      x0 = std::min(x0, line.x[i]);
      x1 = std::max(x1, line.x[i]);
      y0 = std::min(y0, line.y[i]);
      y1 = std::max(y1, line.y[i]);
    }
  }
  if (!(x0 <= x1)) x0 = 0, x1 = 1, y0 = 0, y1 = 1;
  if (x1 - x0 < 1e-12) x0 -= 0.5, x1 += 0.5;
  if (y1 - y0 < 1e-12) y0 -= 0.5, y1 += 0.5;
  const double margin = 0.05 * (y1 - y0);
  y1 += margin;
  if (!options.y_from_zero) y0 -= margin;

  // Room above the area for the title, then the y label under it.
  const cv::Rect area(70, 48, options.width - 90, options.height - 98);
  const auto to_pixel = [&](double x, double y) {
    return cv::Point(
        area.x + static_cast<int>(std::lround((x - x0) / (x1 - x0) * area.width)),
        area.y + area.height - static_cast<int>(std::lround((y - y0) / (y1 - y0) * area.height)));
  };
  cv::putText(image, options.title, {area.x, 22}, cv::FONT_HERSHEY_SIMPLEX, 0.55, ink, 1,
              cv::LINE_AA);
  const double y_step = NiceStep(y1 - y0), x_step = NiceStep(x1 - x0);
  for (double y = std::ceil(y0 / y_step) * y_step; y <= y1 + 1e-9 * y_step; y += y_step) {
    const cv::Point p = to_pixel(x0, y);
    cv::line(image, p, {area.x + area.width, p.y}, grid);
    cv::putText(image, Tick(y, y_step), {8, p.y + 4}, cv::FONT_HERSHEY_SIMPLEX, 0.4, ink, 1,
                cv::LINE_AA);
  }
  for (double x = std::ceil(x0 / x_step) * x_step; x <= x1 + 1e-9 * x_step; x += x_step) {
    const cv::Point p = to_pixel(x, y0);
    cv::line(image, p, {p.x, area.y}, grid);
    cv::putText(image, Tick(x, x_step), {p.x - 10, area.y + area.height + 16},
                cv::FONT_HERSHEY_SIMPLEX, 0.4, ink, 1, cv::LINE_AA);
  }
  cv::rectangle(image, area, ink);
  cv::putText(image, options.x_label, {area.x + area.width / 2 - 30, options.height - 14},
              cv::FONT_HERSHEY_SIMPLEX, 0.45, ink, 1, cv::LINE_AA);
  cv::putText(image, options.y_label, {8, area.y - 8}, cv::FONT_HERSHEY_SIMPLEX, 0.4, ink, 1,
              cv::LINE_AA);
  constexpr double kLegendScale = 0.42;
  int legend_width = 0;
  for (const LineSeries& line : series) {
    int baseline = 0;
    legend_width = std::max(
        legend_width,
        cv::getTextSize(line.name, cv::FONT_HERSHEY_SIMPLEX, kLegendScale, 1, &baseline).width);
  }
  for (size_t s = 0; s < series.size(); ++s) {
    const LineSeries& line = series[s];
    const cv::Scalar colour = kColours[s % (sizeof(kColours) / sizeof(kColours[0]))];
    std::vector<cv::Point> points;
    for (size_t i = 0; i < std::min(line.x.size(), line.y.size()); ++i) {
      if (std::isfinite(line.x[i]) && std::isfinite(line.y[i])) {
        points.push_back(to_pixel(line.x[i], line.y[i]));
      }
    }
    cv::polylines(image, points, false, colour, 2, cv::LINE_AA);
    for (const cv::Point& p : points) cv::circle(image, p, 3, colour, cv::FILLED, cv::LINE_AA);
    // Right-aligned in the plot area, as wide as the longest name.
    const cv::Point legend(area.x + area.width - legend_width - 34,
                           area.y + 18 + 18 * static_cast<int>(s));
    cv::line(image, legend, legend + cv::Point(20, 0), colour, 2, cv::LINE_AA);
    cv::putText(image, line.name, legend + cv::Point(26, 4), cv::FONT_HERSHEY_SIMPLEX, kLegendScale,
                ink, 1, cv::LINE_AA);
  }
  return image;
}

}  // namespace dmask
