# `taut view` (docs/viewer.md): GLFW (Debian libglfw3-dev), OpenGL 3.3 (libgl-dev) and Dear
# ImGui (libimgui-dev: the core as libimgui.a, the GLFW and OpenGL3 backends as sources under
# /usr/share/doc/libimgui-dev/examples/backends, compiled here). Built only when all are found;
# without them `taut view` says so (apps/cli/main.cpp, TAUT_HAS_VIEWER).
option(TAUT_WITH_VIEWER "build taut view when GLFW, OpenGL and imgui are found" ON)
if(NOT TAUT_WITH_VIEWER)
  return()
endif()
find_package(glfw3 3.3 QUIET)
set(OpenGL_GL_PREFERENCE GLVND)
find_package(OpenGL QUIET COMPONENTS OpenGL)
find_path(IMGUI_INCLUDE_DIR imgui.h PATH_SUFFIXES imgui)
find_library(IMGUI_LIB imgui)
find_library(STB_LIB stb)  # libimgui.a needs stb_truetype and stb_rect_pack (libstb-dev, a dependency of libimgui-dev)
find_path(IMGUI_BACKEND_DIR imgui_impl_opengl3.cpp
  PATHS ${IMGUI_INCLUDE_DIR}/backends /usr/share/doc/libimgui-dev/examples/backends NO_DEFAULT_PATH)
find_path(IMGUI_BACKEND_INCLUDE_DIR imgui_impl_opengl3.h PATHS ${IMGUI_INCLUDE_DIR}/backends NO_DEFAULT_PATH)
if(NOT (glfw3_FOUND AND OpenGL_OpenGL_FOUND AND IMGUI_INCLUDE_DIR AND IMGUI_LIB AND STB_LIB AND IMGUI_BACKEND_DIR AND IMGUI_BACKEND_INCLUDE_DIR))
  message(STATUS "taut view: not built (needs libglfw3-dev, libgl-dev and libimgui-dev: scripts/install-deps.sh)")
  return()
endif()
message(STATUS "taut view: GLFW ${glfw3_VERSION}, imgui from ${IMGUI_LIB}")

# The backends are imgui's code: compiled without taut's warnings.
add_library(taut_imgui_backends STATIC ${IMGUI_BACKEND_DIR}/imgui_impl_glfw.cpp ${IMGUI_BACKEND_DIR}/imgui_impl_opengl3.cpp)
target_include_directories(taut_imgui_backends SYSTEM PUBLIC ${IMGUI_INCLUDE_DIR} ${IMGUI_BACKEND_INCLUDE_DIR})
target_link_libraries(taut_imgui_backends PUBLIC ${IMGUI_LIB} ${STB_LIB} glfw OpenGL::OpenGL ${CMAKE_DL_LIBS})

add_library(taut_viewer STATIC viewer.cpp session.cpp)
target_include_directories(taut_viewer PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(taut_viewer PUBLIC taut::taut PRIVATE taut_imgui_backends taut_warnings)
