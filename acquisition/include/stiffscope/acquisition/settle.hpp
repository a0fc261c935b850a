// acquisition/settle.hpp - has the scene stopped moving? Frame differencing between consecutive sets of frames, so that
// a weight still swinging on its string is never captured: each image is reduced to block means, consecutive block
// means are differenced, and the largest change is compared with the noise of the changes (their robust spread over
// the image, most blocks seeing only noise). The scene is still when no block moved for a number of frames in a row.
#pragma once
#include <opencv2/core.hpp>
#include <vector>

namespace stiffscope::acquisition {

struct SettleOptions {
  int block_px = 16;           // side of the blocks averaged before differencing
  double threshold_sigma = 7;  // a block whose mean changed by more than this many noise sigmas has moved
  int still_frames = 3;        // consecutive still differences for "settled"
  double timeout_s = 60;       // the capture driver gives up after this long (one sentence naming the camera)
  // Empty when usable, else one phrase naming the field.
  std::string check() const;
};

struct SettleReading {
  double motion_sigma = 0;  // the largest block change of this set, in noise sigmas (0 for the first set)
  int moving_camera = -1;   // the camera where it was, -1 when still
  int still_count = 0;      // consecutive still differences so far
  bool settled = false;
};

class SettleDetector {
 public:
  explicit SettleDetector(const SettleOptions& options = {});
  void reset();  // forget the previous frames (after a change the operator made)
  // One set of images (one per camera, the same cameras each time).
  SettleReading update(const std::vector<cv::Mat>& images);
  const SettleReading& last() const { return last_; }
  const SettleOptions& options() const { return opt_; }

 private:
  SettleOptions opt_;
  std::vector<cv::Mat> previous_;  // block means, CV_32F
  SettleReading last_;
};

// The largest block-mean change between two images of one camera, in robust noise sigmas (exposed for the tests).
double block_motion_sigma(const cv::Mat& a, const cv::Mat& b, int block_px);

}  // namespace stiffscope::acquisition
