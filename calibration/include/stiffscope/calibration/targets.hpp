// calibration/targets.hpp - calibration targets as data: a chessboard (inner corners) or a grid of dark dots,
// optionally with three "donut" markers (a dot with a white hole) that anchor the dot coordinates. A target is
// read from a spec string (chessboard:COLSxROWS:SIZEmm, dots:COLSxROWS:PITCHmm[:donut]) or a YAML file, and
// detected in an image by the detector its kind names (an interface: CalibrationTarget::detect).
//
// Plate frame: the target lies in its plane z = 0. Chessboard: x along the COLS corners, y along the ROWS,
// origin at the first inner corner, oriented by the colour of the first square (so COLS + ROWS must be odd).
// Donut dot grid: the markers form an L; the origin is the marker at the L's corner, x points along its longer
// arm, y along the shorter one; every dot of the lattice that is found is used, its id is its lattice index
// (i, j) in that frame (so the spec need not say where the markers sit). Dot grid without markers: the whole
// COLS x ROWS grid must be seen; x along COLS, origin at the grid corner that makes x and y point along the
// image's +u and +v as nearly as possible (so views must not be turned by more than 90 degrees).
#pragma once
#include <Eigen/Core>
#include <filesystem>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

namespace stiffscope::calibration {

// One target point found in one image.
struct PointObservation {
  int id = 0;                                         // the target point (CalibrationTarget::nominal_point_m)
  Eigen::Vector2d uv_px = Eigen::Vector2d::Zero();    // dots: the centre of the fitted ellipse
  Eigen::Matrix2d cov_px2 = Eigen::Matrix2d::Zero();  // the detector's covariance; zero when it gives none
};

// What a detector found in one image.
struct TargetDetection {
  bool found = false;
  std::string reason;  // when !found: one phrase ("no 9x6 chessboard found", "only 2 donut markers found")
  std::vector<PointObservation> points;
  int dropped_at_border = 0;  // dots cut by the image border
  int ignored_blobs = 0;      // dark blobs that are not on the lattice (specks, marks, the markers themselves)
  int failed_refinements = 0; // dots whose sub-pixel fit failed (not used)
  double dot_diameter_px = 0; // dot targets: median equal-area diameter of the used dots
  // dot targets: median ratio of a dot's diameter to the local lattice spacing (estimates the printed diameter)
  double dot_diameter_per_pitch = 0;
};

// Where the three donut markers are printed, as grid indices (column, row) of the COLS x ROWS grid. Optional for
// detection (the L is found in the image); needed to render the target, and when given, dots outside the grid
// are ignored and the arms found must match it.
struct MarkerLayout {
  Eigen::Vector2i corner{0, 0};
  Eigen::Vector2i x_end{0, 0};  // the end of the longer arm
  Eigen::Vector2i y_end{0, 0};  // the end of the shorter arm
};

struct TargetSpec {
  enum class Kind { Chessboard, Dots };
  Kind kind = Kind::Chessboard;
  int cols = 0, rows = 0;          // chessboard: inner corners; dots: dots
  double pitch_m = 0;              // square size or dot pitch
  bool donut = false;              // dots: three donut markers anchor the coordinates
  double dot_diameter_m = 0;       // dots: printed diameter; 0 = estimated from the images
  double hole_diameter_m = 0;      // donut markers' hole (rendering only); 0 = 0.4 x dot diameter
  std::optional<MarkerLayout> markers;
  std::string source;              // the spec string or the file (messages)

  // Empty when usable; else one phrase naming the field.
  std::string check() const;
  // The canonical spec string (chessboard:9x6:25mm, dots:10x8:3.5mm:donut).
  std::string to_string() const;
};

// Parses a spec string or, when `spec` names an existing file, reads that YAML file:
//   kind: chessboard | dots, inner_corners: [COLS, ROWS] (chessboard) or dots: [COLS, ROWS], square_mm | pitch_mm,
//   donut: true|false, dot_diameter_mm (optional), hole_diameter_mm (optional),
//   markers: {corner: [c, r], x_end: [c, r], y_end: [c, r]} (optional; grid indices)
// Throws std::invalid_argument with one sentence naming the spec or the file and field at fault.
TargetSpec parse_target_spec(const std::string& spec);

// A target point's lattice index packed into an id and back (dots: (i, j) may be negative).
int point_id(int i, int j);
Eigen::Vector2i point_index(int id);
// "(3,-2)": the point's lattice index, for messages and JSON.
std::string point_label(int id);

struct DetectOptions {
  double full_scale = 0;        // 0: from the image type (vision::full_scale_of)
  int min_points = 8;           // fewer points than this: the view is not used
  double min_dot_diameter_px = 8;  // dot targets: smaller dark blobs are specks
  // Throws std::invalid_argument (one sentence naming the field) when a field is out of its range.
  void check() const;
};

// The target interface: its nominal points and its detector.
class CalibrationTarget {
 public:
  virtual ~CalibrationTarget() = default;
  const TargetSpec& spec() const { return spec_; }
  // Nominal position of point `id` on the plate (z = 0), m.
  Eigen::Vector3d nominal_point_m(int id) const;
  // The printed radius of a dot (for the projected-circle model), m; 0 for corners.
  virtual double dot_radius_m() const { return 0; }
  // Finds the target in a grey image (8 or 16 bit).
  virtual TargetDetection detect(const cv::Mat& grey, const DetectOptions& opt = {}) const = 0;
  // A phrase describing the target ("a chessboard of 9x6 inner corners").
  std::string describe() const;

 protected:
  explicit CalibrationTarget(TargetSpec s) : spec_(std::move(s)) {}
  TargetSpec spec_;
};

// The target for a spec (chessboard or dot grid).
std::unique_ptr<CalibrationTarget> make_target(const TargetSpec& spec);

// Where the printed shapes of a target are (for rendering): discs with an optional hole, and chessboard squares.
struct PrintedDisc {
  Eigen::Vector2d center_m = Eigen::Vector2d::Zero();
  double diameter_m = 0;
  double hole_diameter_m = 0;  // 0: a filled dot
};
struct PrintedSquare {
  Eigen::Vector2d min_m = Eigen::Vector2d::Zero(), max_m = Eigen::Vector2d::Zero();
};
struct PrintedLayout {
  std::vector<PrintedDisc> discs;
  std::vector<PrintedSquare> squares;
  std::vector<int> disc_ids;  // point id of each disc (-1 for markers, which are not measured)
};
// The printed layout in the plate frame (dot grids need spec.markers when donut; throws std::invalid_argument).
PrintedLayout printed_layout(const TargetSpec& spec);

}  // namespace stiffscope::calibration
