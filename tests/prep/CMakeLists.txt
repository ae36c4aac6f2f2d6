include(mesh.cmake)
include(centerline.cmake)
include(tets.cmake)
include(pipeline.cmake)
