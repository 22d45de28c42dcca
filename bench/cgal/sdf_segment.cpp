// sdf_segment: CGAL SDF segmentation peer baseline for Handhold benchmarks.
//
// Usage: sdf_segment <mesh.off> [labels.seg]
//
// Reads a closed triangle mesh from an OFF file into a CGAL::Surface_mesh
// (Simple_cartesian<double>), runs CGAL::sdf_values with its defaults
// (cone angle 2*pi/3, 25 rays, postprocess) and
// CGAL::segmentation_from_sdf_values with its defaults (k = 5 clusters,
// smoothing lambda = 0.26), and prints a single JSON line on stdout:
//
//   {"vertices":V,"faces":F,"sdf_s":T1,"segmentation_s":T2,"segments":S,
//    "peak_rss_mb":M}
//
// peak_rss_mb is the process's peak resident set size (VmHWM), file reading
// included.
//
// Timings use std::chrono::steady_clock and exclude reading the file.
// With the optional second argument the per-face segment ids are written one
// per line in face order (the PSB .seg format). Faces are numbered in file
// order: the OFF reader adds faces to the Surface_mesh in the order read.
//
// Exit codes: 0 success; 2 on any error (bad usage, unreadable file, empty or
// non-triangle mesh, unwritable label file), with a message on stderr.

#include <CGAL/Simple_cartesian.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/boost/graph/helpers.h>
#include <CGAL/boost/graph/IO/OFF.h>
#include <CGAL/mesh_segmentation.h>

#include <sys/resource.h>

#include <chrono>
#include <cstddef>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <string>

namespace {

using Kernel = CGAL::Simple_cartesian<double>;
using Mesh = CGAL::Surface_mesh<Kernel::Point_3>;
using face_descriptor = boost::graph_traits<Mesh>::face_descriptor;

constexpr int kExitError = 2;  // exit status for every error

// Peak resident set size of this process in MiB.
//
// Reads VmHWM from /proc/self/status: the high-water mark of this process's own
// address space, which starts afresh at exec. getrusage's ru_maxrss is only a
// fallback, because Linux carries the pre-exec peak of the forking parent into it
// (a driver spawned from a Python process would report Python's RSS).
double peak_rss_mb() {
  constexpr double kKibPerMib = 1024.0;  // both sources report KiB
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line)) {
    if (line.rfind("VmHWM:", 0) == 0) {
      return std::stod(line.substr(line.find(':') + 1)) / kKibPerMib;
    }
  }
  struct rusage usage {};
  if (getrusage(RUSAGE_SELF, &usage) != 0) {
    return -1.0;
  }
  return static_cast<double>(usage.ru_maxrss) / kKibPerMib;
}

double seconds_since(std::chrono::steady_clock::time_point start) {
  const std::chrono::duration<double> elapsed = std::chrono::steady_clock::now() - start;
  return elapsed.count();
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || argc > 3) {
    std::cerr << "usage: " << argv[0] << " <mesh.off> [labels.seg]\n";
    return kExitError;
  }
  const std::string in_path = argv[1];

  Mesh mesh;
  {
    std::ifstream in(in_path);
    if (!in) {
      std::cerr << "error: cannot open '" << in_path << "'\n";
      return kExitError;
    }
    if (!CGAL::IO::read_OFF(in, mesh) || mesh.is_empty()) {
      std::cerr << "error: cannot read '" << in_path
                << "' as a non-empty OFF polygon mesh (bad file or non-manifold input)\n";
      return kExitError;
    }
  }
  if (!CGAL::is_triangle_mesh(mesh)) {
    std::cerr << "error: '" << in_path << "' is not a pure triangle mesh\n";
    return kExitError;
  }

  auto sdf_pmap = mesh.add_property_map<face_descriptor, double>("f:sdf", 0.0).first;
  auto seg_pmap = mesh.add_property_map<face_descriptor, std::size_t>("f:sid", 0).first;

  const auto t_sdf = std::chrono::steady_clock::now();
  CGAL::sdf_values(mesh, sdf_pmap);  // defaults: cone 2*pi/3, 25 rays, postprocess
  const double sdf_s = seconds_since(t_sdf);

  const auto t_seg = std::chrono::steady_clock::now();
  // defaults: number_of_clusters = 5, smoothing_lambda = 0.26
  const std::size_t segments = CGAL::segmentation_from_sdf_values(mesh, sdf_pmap, seg_pmap);
  const double segmentation_s = seconds_since(t_seg);

  if (argc == 3) {
    const std::string out_path = argv[2];
    std::ofstream out(out_path);
    if (!out) {
      std::cerr << "error: cannot open '" << out_path << "' for writing\n";
      return kExitError;
    }
    for (face_descriptor f : faces(mesh)) {
      out << seg_pmap[f] << '\n';
    }
    out.flush();
    if (!out) {
      std::cerr << "error: failed writing '" << out_path << "'\n";
      return kExitError;
    }
  }

  std::printf(
      "{\"vertices\":%zu,\"faces\":%zu,\"sdf_s\":%.6f,\"segmentation_s\":%.6f,"
      "\"segments\":%zu,\"peak_rss_mb\":%.3f}\n",
      static_cast<std::size_t>(num_vertices(mesh)), static_cast<std::size_t>(num_faces(mesh)),
      sdf_s, segmentation_s, segments, peak_rss_mb());
  return 0;
}
