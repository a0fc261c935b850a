// analysis/device_writer.hpp - the corrected model as a device file: the source device file (config/hiphad.yaml
// format) with a joint set "identified" and corrected material and sections, carrying the fitted effects a device
// file can hold (joint stiffness and link section scales shared by every leg, the modulus, the global compliance
// scale folded into every spring and the modulus - exact). Effects that no device file can hold (per-leg effects,
// camera, clearance, base, load, encoder, drift, friction, slopes, backlash) are listed as left out.
#pragma once
#include <string>
#include <vector>

#include "stiffscope/analysis/candidates.hpp"
#include "stiffscope/analysis/diagnosis/fit.hpp"

namespace stiffscope::analysis {

struct CorrectedDevice {
  std::string yaml;                    // the file text (with a header comment)
  std::vector<std::string> left_out;  // candidate names a device file cannot hold
};
// Whether the effect a candidate adds (at any value) is one a device file can hold.
bool device_file_can_hold(const Candidate& c);
// `program` names the writer in the header ("stiffscope diagnose"). Throws std::runtime_error naming the source file
// if it cannot be read back.
CorrectedDevice corrected_device_file(const DeviceModel& m, const JointSet& nominal, const CandidateTable& table,
                                      const FitResult& fit, const std::string& program);

}  // namespace stiffscope::analysis
