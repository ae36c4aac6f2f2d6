#include "prep/export_mesh.h"

#include <assimp/Exporter.hpp>
#include <assimp/material.h>
#include <assimp/scene.h>

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <filesystem>
#include <map>
#include <memory>
#include <set>

#include "common/error.h"

namespace vessel::prep {
namespace {

namespace fs = std::filesystem;

std::string lowercase(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

// The assimp format id for an extension: where assimp has several (ASCII and binary), the
// compact one; otherwise the first exporter that claims the extension. Empty if none.
std::string format_for(const std::string& extension) {
  static const std::map<std::string, std::string> preferred = {
      {"stl", "stlb"}, {"ply", "plyb"}, {"obj", "obj"}, {"gltf", "gltf2"}, {"glb", "glb2"}, {"x", "x"}};
  Assimp::Exporter exporter;
  std::set<std::string> ids;
  std::string first;
  for (size_t i = 0; i < exporter.GetExportFormatCount(); ++i) {
    const aiExportFormatDesc* d = exporter.GetExportFormatDescription(i);
    ids.insert(d->id);
    if (first.empty() && lowercase(d->fileExtension) == extension) first = d->id;
  }
  const auto it = preferred.find(extension);
  if (it != preferred.end() && ids.count(it->second)) return it->second;
  return first;
}

// One mesh, one node, assimp's default material: the smallest scene every exporter accepts.
std::unique_ptr<aiScene> make_scene(const SurfaceMesh& mesh) {
  auto scene = std::make_unique<aiScene>();
  scene->mRootNode = new aiNode();
  scene->mRootNode->mNumMeshes = 1;
  scene->mRootNode->mMeshes = new unsigned[1]{0};
  scene->mNumMaterials = 1;
  scene->mMaterials = new aiMaterial*[1]{new aiMaterial()};
  scene->mNumMeshes = 1;
  scene->mMeshes = new aiMesh*[1]{new aiMesh()};
  aiMesh& m = *scene->mMeshes[0];
  m.mMaterialIndex = 0;
  m.mPrimitiveTypes = aiPrimitiveType_TRIANGLE;
  m.mNumVertices = static_cast<unsigned>(mesh.vertices.rows());
  m.mVertices = new aiVector3D[m.mNumVertices];
  for (unsigned v = 0; v < m.mNumVertices; ++v)
    m.mVertices[v] = aiVector3D(static_cast<ai_real>(mesh.vertices(v, 0)), static_cast<ai_real>(mesh.vertices(v, 1)),
                                static_cast<ai_real>(mesh.vertices(v, 2)));
  m.mNumFaces = static_cast<unsigned>(mesh.triangles.rows());
  m.mFaces = new aiFace[m.mNumFaces];
  for (unsigned f = 0; f < m.mNumFaces; ++f) {
    m.mFaces[f].mNumIndices = 3;
    m.mFaces[f].mIndices = new unsigned[3];
    for (int k = 0; k < 3; ++k) m.mFaces[f].mIndices[k] = static_cast<unsigned>(mesh.triangles(f, k));
  }
  return scene;
}

}  // namespace

std::vector<std::string> export_mesh_extensions() {
  Assimp::Exporter exporter;
  std::set<std::string> extensions;
  for (size_t i = 0; i < exporter.GetExportFormatCount(); ++i)
    extensions.insert(lowercase(exporter.GetExportFormatDescription(i)->fileExtension));
  return {extensions.begin(), extensions.end()};
}

void export_mesh(const std::string& path, const SurfaceMesh& mesh) {
  const fs::path target(path);
  std::string extension = lowercase(target.extension().string());
  if (!extension.empty()) extension.erase(0, 1);
  const std::string format = format_for(extension);
  if (format.empty()) {
    std::string known;
    for (const std::string& e : export_mesh_extensions()) known += (known.empty() ? "" : ", ") + e;
    throw InputError(path, "", "cannot export to '." + extension + "': assimp exports " + known);
  }
  if (mesh.vertices.rows() == 0 || mesh.triangles.rows() == 0)
    throw InputError(path, "", "nothing to export: the mesh has no triangles");
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f)
    for (int k = 0; k < 3; ++k)
      if (mesh.triangles(f, k) < 0 || mesh.triangles(f, k) >= mesh.vertices.rows())
        throw InputError(path, "triangle " + std::to_string(f), "names a vertex out of range");

  const fs::path folder = target.has_parent_path() ? target.parent_path() : fs::path(".");
  static std::atomic<int> counter{0};
  const fs::path staging = folder / ("." + target.filename().string() + ".tmp-" + std::to_string(::getpid()) + "-" +
                                     std::to_string(counter++));
  std::error_code error;
  fs::remove_all(staging, error);
  if (!fs::create_directory(staging, error) || error)
    throw InputError(path, "", "cannot create a temporary folder beside it: " + error.message());
  auto cleanup = [&staging] {
    std::error_code ignored;
    fs::remove_all(staging, ignored);
  };

  try {
    const std::unique_ptr<aiScene> scene = make_scene(mesh);
    Assimp::Exporter exporter;
    const fs::path staged = staging / target.filename();
    if (exporter.Export(scene.get(), format, staged.string()) != aiReturn_SUCCESS)
      throw InputError(path, "", std::string("export failed (assimp: ") + exporter.GetErrorString() + ")");
    if (!fs::exists(staged)) throw InputError(path, "", "export failed: assimp wrote no file");
    // side files first, the main file last
    for (const fs::directory_entry& entry : fs::directory_iterator(staging)) {
      if (entry.path() == staged) continue;
      fs::rename(entry.path(), folder / entry.path().filename(), error);
      if (error) throw InputError(path, "", "cannot move " + entry.path().filename().string() + " into place: " + error.message());
    }
    fs::rename(staged, target, error);
    if (error) throw InputError(path, "", "cannot move the exported file into place: " + error.message());
  } catch (...) {
    cleanup();
    throw;
  }
  cleanup();
}

}  // namespace vessel::prep
