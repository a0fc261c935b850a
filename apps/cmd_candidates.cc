// stiffscope candidates: the candidate effects the diagnosis may attribute (the names --candidates takes), with what
// each means and the units of its parameters (analysis/EFFECTS.md describes the effects).
#include <cstdio>
#include <nlohmann/json.hpp>

#include "command.hpp"
#include "options.hpp"
#include "stiffscope/analysis/diagnosis.hpp"
#include "stiffscope/recordings/atomic_file.hpp"

namespace {

using namespace stiffscope::analysis;

stiffscope::app::Register reg(
    "candidates", "List the candidate effects (the names --candidates takes), what each means and its parameters' units",
    [](CLI::App& app, stiffscope::app::Files& io) {
      namespace a = stiffscope::app;
      auto json_out = std::make_shared<std::string>();
      a::add_json(app, io, *json_out, "the list as JSON");
      app.footer(a::examples({"stiffscope candidates", "stiffscope diagnose --measured campaign.json --candidates j1_rz_all,clearance"}));
      return [json_out, &io] {
        nlohmann::json j = nlohmann::json::array();
        for (const Candidate& c : candidate_library()) {
          j.push_back({{"name", c.name}, {"effect", c.effect}, {"location", c.location}, {"parameters", c.params}});
          if (io.stdout_taken()) continue;
          std::string params;
          for (const auto& p : c.params) params += (params.empty() ? "" : "; ") + p;
          std::printf("%-26s %-26s %s\n%26s %s\n", c.name.c_str(), c.effect.c_str(), c.location.c_str(), "", params.c_str());
        }
        if (!json_out->empty()) stiffscope::recordings::write_file_atomically(*json_out, j.dump(1) + "\n");
        return 0;
      };
    });

}  // namespace
