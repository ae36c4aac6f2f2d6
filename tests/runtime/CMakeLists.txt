include(models.cmake)
include(collision.cmake)
