#include "io/obj.h"

#include <cmath>
#include <fstream>
#include <sstream>

namespace arsim::io {

TriangleMesh read_obj(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw ObjError(path + ": cannot open");
  TriangleMesh m;
  std::string line;
  int line_no = 0;
  auto fail = [&](const std::string& what) { throw ObjError(path + ":" + std::to_string(line_no) + ": " + what); };
  while (std::getline(f, line)) {
    ++line_no;
    std::istringstream in(line);
    std::string tag;
    if (!(in >> tag) || tag[0] == '#') continue;
    if (tag == "v") {
      Vec3 p;
      if (!(in >> p.x >> p.y >> p.z) || !is_finite(p)) fail("expected three finite vertex coordinates");
      m.vertices.push_back(p);
    } else if (tag == "f") {
      std::vector<int> idx;
      std::string item;
      while (in >> item) {
        // v, v/vt, v//vn or v/vt/vn; negative indices count from the end.
        int v = 0;
        try {
          v = std::stoi(item.substr(0, item.find('/')));
        } catch (const std::exception&) {
          fail("bad face index '" + item + "'");
        }
        const int n = int(m.vertices.size());
        const int i = v > 0 ? v - 1 : n + v;
        if (v == 0 || i < 0 || i >= n) fail("face index " + std::to_string(v) + " outside the " + std::to_string(n) +
                                            " vertices read so far");
        idx.push_back(i);
      }
      if (idx.size() < 3) fail("a face needs at least three vertices");
      for (std::size_t k = 1; k + 1 < idx.size(); ++k) m.triangles.push_back({idx[0], idx[k], idx[k + 1]});
    }
  }
  if (m.triangles.empty()) throw ObjError(path + ": no faces");
  return m;
}

}  // namespace arsim::io
