// xdmf3_dump FILE.xmf: reads an XDMF file with the Xdmf 3 library (libxdmf3, the library that
// ParaView's Xdmf3 readers are built on) and prints every array of every grid of its first grid
// collection, as text that tests/xdmf/test_xdmf_sidecar.py compares with the HDF5 file:
//   grid K TIME
//   topology TYPE NODES_PER_ELEMENT
//   NAME CENTER SIZE V0 V1 ...     (connectivity and geometry first, then the attributes)
// Exit code 1 with a message when the library refuses the file.
#include <XdmfArray.hpp>
#include <XdmfAttribute.hpp>
#include <XdmfAttributeCenter.hpp>
#include <XdmfDomain.hpp>
#include <XdmfError.hpp>
#include <XdmfGeometry.hpp>
#include <XdmfGridCollection.hpp>
#include <XdmfReader.hpp>
#include <XdmfTime.hpp>
#include <XdmfTopology.hpp>
#include <XdmfTopologyType.hpp>
#include <XdmfUnstructuredGrid.hpp>
#include <cstdio>
#include <exception>
#include <string>

namespace {

void Dump(const std::string& name, const char* center, const shared_ptr<XdmfArray>& a) {
  if (!a->isInitialized()) a->read();  // as vtkXdmf3DataSet does before converting an array
  std::printf("%s %s %u", name.c_str(), center, a->getSize());
  for (unsigned i = 0; i < a->getSize(); ++i) std::printf(" %.17g", a->getValue<double>(i));
  std::printf("\n");
}

const char* CenterName(const shared_ptr<const XdmfAttributeCenter>& c) {
  if (c == XdmfAttributeCenter::Node()) return "Node";
  if (c == XdmfAttributeCenter::Cell()) return "Cell";
  return "Other";
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: xdmf3_dump FILE.xmf\n");
    return 2;
  }
  try {
    shared_ptr<XdmfReader> reader = XdmfReader::New();
    shared_ptr<XdmfDomain> domain = shared_dynamic_cast<XdmfDomain>(reader->read(argv[1]));
    if (!domain || domain->getNumberGridCollections() != 1) {
      std::fprintf(stderr, "%s: expected one grid collection in the domain\n", argv[1]);
      return 1;
    }
    shared_ptr<XdmfGridCollection> collection = domain->getGridCollection(0);
    if (collection->getType() != XdmfGridCollectionType::Temporal()) {
      std::fprintf(stderr, "%s: the grid collection is not Temporal\n", argv[1]);
      return 1;
    }
    for (unsigned k = 0; k < collection->getNumberUnstructuredGrids(); ++k) {
      shared_ptr<XdmfUnstructuredGrid> grid = collection->getUnstructuredGrid(k);
      std::printf("grid %u %.17g\n", k, grid->getTime()->getValue());
      shared_ptr<XdmfTopology> topology = grid->getTopology();
      std::printf("topology %s %u\n", topology->getType()->getName().c_str(),
                  topology->getType()->getNodesPerElement());
      Dump("connectivity", "Cell", topology);
      Dump("position", "Node", grid->getGeometry());
      for (unsigned i = 0; i < grid->getNumberAttributes(); ++i) {
        shared_ptr<XdmfAttribute> a = grid->getAttribute(i);
        Dump(a->getName(), CenterName(a->getCenter()), a);
      }
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: %s\n", argv[1], e.what());
    return 1;
  }
  return 0;
}
