// The chessboard detector: OpenCV's findChessboardCorners (then findChessboardCornersSB when it fails) and
// cornerSubPix; the corners are put in the plate frame's order (x along COLS, right-handed as the camera sees the
// printed side, the square between corners (0,0) and (1,1) dark).
#include <algorithm>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "stiffscope/calibration/targets.hpp"
#include "stiffscope/vision/image_io.hpp"

namespace stiffscope::calibration {
namespace {

class ChessboardTarget final : public CalibrationTarget {
 public:
  explicit ChessboardTarget(TargetSpec s) : CalibrationTarget(std::move(s)) {}

  TargetDetection detect(const cv::Mat& grey, const DetectOptions& opt) const override {
    TargetDetection out;
    const std::string grid = std::to_string(spec_.cols) + "x" + std::to_string(spec_.rows);
    if (grey.empty()) {
      out.reason = "the image is empty";
      return out;
    }
    cv::Mat g8;
    if (grey.depth() == CV_8U) g8 = grey;
    else grey.convertTo(g8, CV_8U, 255.0 / (opt.full_scale > 0 ? opt.full_scale : vision::full_scale_of(grey)));
    const cv::Size pattern(spec_.cols, spec_.rows);
    std::vector<cv::Point2f> corners;
    bool ok = cv::findChessboardCorners(g8, pattern, corners, cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE);
    if (!ok) ok = cv::findChessboardCornersSB(g8, pattern, corners, cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_EXHAUSTIVE);
    if (!ok || static_cast<int>(corners.size()) != spec_.cols * spec_.rows) {
      out.reason = "no chessboard of " + grid + " inner corners found";
      return out;
    }
    // Sub-pixel corners. The window (half-size) is 0.3 of the corner spacing, at most 11 px: a window reaching past the
    // neighbouring corners (OpenCV's sample uses 11 on 25-35 px squares) lets the board's outer edge pull the corners
    // of the first and last columns by 1-4 px; on OpenCV's stereo sample this halves the calibration's RMS.
    double spacing = 1e9;
    for (int r = 0; r < spec_.rows; ++r)
      for (int c = 0; c + 1 < spec_.cols; ++c)
        spacing = std::min(spacing, static_cast<double>(cv::norm(corners[r * spec_.cols + c + 1] - corners[r * spec_.cols + c])));
    const int win = std::clamp(static_cast<int>(spacing * 0.3), 2, 11);
    cv::cornerSubPix(g8, corners, cv::Size(win, win), cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 100, 1e-4));
    auto at = [&](int c, int r) { return corners[static_cast<size_t>(r * spec_.cols + c)]; };
    // Right-handed as seen (x right, y down when the printed side faces the camera): mirror the columns if not.
    const cv::Point2f ex = at(1, 0) - at(0, 0), ey = at(0, 1) - at(0, 0);
    if (ex.x * ey.y - ex.y * ey.x < 0) {
      for (int r = 0; r < spec_.rows; ++r)
        std::reverse(corners.begin() + r * spec_.cols, corners.begin() + (r + 1) * spec_.cols);
    }
    // The square between corners (0,0) and (1,1) is dark; turn the board by 180 degrees if it is light (COLS + ROWS
    // odd makes this unambiguous).
    auto cell_level = [&](int c, int r) {
      const cv::Point2f m = (at(c, r) + at(c + 1, r) + at(c, r + 1) + at(c + 1, r + 1)) * 0.25f;
      const int x = std::clamp(static_cast<int>(std::lround(m.x)), 1, g8.cols - 2);
      const int y = std::clamp(static_cast<int>(std::lround(m.y)), 1, g8.rows - 2);
      return cv::mean(g8(cv::Rect(x - 1, y - 1, 3, 3)))[0];
    };
    double first = 0, second = 0;  // cells of the first and the opposite colour along the first row
    int n1 = 0, n2 = 0;
    for (int c = 0; c + 1 < spec_.cols; ++c) {
      const double v = cell_level(c, 0);
      if (c % 2 == 0) first += v, ++n1;
      else second += v, ++n2;
    }
    if (n1 && n2 && first / n1 > second / n2) std::reverse(corners.begin(), corners.end());
    for (int r = 0; r < spec_.rows; ++r)
      for (int c = 0; c < spec_.cols; ++c)
        out.points.push_back({point_id(c, r), Eigen::Vector2d(at(c, r).x, at(c, r).y), Eigen::Matrix2d::Zero()});
    if (static_cast<int>(out.points.size()) < opt.min_points) {
      out.points.clear();
      out.reason = "too few corners";
      return out;
    }
    out.found = true;
    return out;
  }
};

}  // namespace

std::unique_ptr<CalibrationTarget> make_dot_grid_target(const TargetSpec& spec);

std::unique_ptr<CalibrationTarget> make_target(const TargetSpec& spec) {
  const std::string why = spec.check();
  if (!why.empty()) throw std::invalid_argument("target " + spec.source + ": " + why + ".");
  if (spec.kind == TargetSpec::Kind::Chessboard) return std::make_unique<ChessboardTarget>(spec);
  return make_dot_grid_target(spec);
}

}  // namespace stiffscope::calibration
