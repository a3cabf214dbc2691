// lane-lcm-samples: writes one encoded sample of every lane type to DIR/<type>.bin, for the Java
// jar check (tests/core/jar_check.sh).
#include <fstream>

#include "core/cli.h"
#include "tests/core/lcm_samples.h"

int main(int argc, char** argv) {
  CLI::App app{"Write one LCM-encoded sample of every lane type (for the Java decode check)", "lane-lcm-samples"};
  std::string dir;
  app.add_option("dir", dir, "output directory")->required();
  return lane::run_cli(app, argc, argv, [&] {
    for (auto& [name, bytes] : lane::testing::all_samples()) {
      std::ofstream f(dir + "/" + name + ".bin", std::ios::binary);
      if (!f) throw std::runtime_error("cannot write " + dir);
      f.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    }
    return 0;
  });
}
