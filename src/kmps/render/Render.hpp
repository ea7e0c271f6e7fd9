#pragma once
// kmps render: PNGs of a run's frames, read from the run directory alone (frames/*.h5, case.resolved.toml).
// 3D: the free surface rendered by POV-Ray in an editable scene (DIR/scene.pov, never overwritten) with the tank as
// glass; 2D: the particles as disks coloured by pressure, a colour bar, the time and the iso-line, drawn here.
#include <string>
#include <vector>

namespace kmps::render
{

struct RenderOptions
{
    std::string run_dir;
    std::string out_dir; // default RUN_DIR/render
    enum class Select
    {
        Last,
        Frame,
        Time,
        All
    } select = Select::Last;
    int frame = 0;
    double time = 0.0;
    int width = 1280;
    int height = 720;
    bool movie = false;
    bool export_only = false; // PLY and POV-Ray mesh files only, no pictures
    bool remesh = false;      // the surface computed again from the frame's particles, timed (best of 3)
    // Filled in by check(): the frames to render (indices into the run's frames) and the run's frame files.
    std::vector<int> frames;
    std::vector<std::string> frame_files;
};

// Parses the arguments after "render"; "" or the message naming the flag (exit code 2).
std::string parseRenderArgs( const std::vector<std::string>& args, RenderOptions& options );

// Checks the run directory, the selection and the programs needed (povray in 3D, ffmpeg for --movie), and fills
// options.frames; returns "" or the message. `code` is 2 for bad input, 4 for a missing program.
std::string checkRender( RenderOptions& options, int& code );

// Renders; returns the exit code (0; 4 when povray or ffmpeg fails, after printing its own error). Needs Kokkos
// initialized only where a frame has no surface (it is then computed on the host).
int renderRun( const RenderOptions& options );

} // namespace kmps::render
