// The one list of GPU commands. Everything about a command in a trace follows from its entry here:
// the command struct (traces/commands.h), the recorder's hook the Device calls, the file encoding
// (write and read, traces/trace_file.cpp), the validator's reference checks and the replay dispatch
// (traces/replay.cpp). Add a command here and the compiler asks for its Device apply() and nothing else.
//
// TESSERA_COMMAND(Name, opcode, fields): `opcode` is the stable u8 written to the file (never reuse one).
// TESSERA_FIELD(Type, name): fields in file order. Types (encodings in docs/trace-format.md):
//   uint32_t, uint64_t, float, std::string    plain values
//   NewId        the resource id a creation gets (the device's creation index; checked to be the next one)
//   TextureId, BufferId, AnyId   references to an existing resource of that kind (AnyId: either kind)
//   Blob         bytes stored once in the blob section (deduplicated by content hash), referenced by index
//   TextureDesc, RenderPassDesc, DrawCommand, DispatchCommand, CameraFields, CulledList, PassUsesList
//                structures with their own encoders; their resource references and shader names are
//                checked like the plain references
//
// Frame boundaries are commands too: FrameBegin/FrameEnd carry what a run report needs per frame.

TESSERA_COMMAND(FrameBegin, 1,
  TESSERA_FIELD(uint32_t, frame)
  TESSERA_FIELD(float, time_s)
  TESSERA_FIELD(CameraFields, camera))
TESSERA_COMMAND(FrameEnd, 2,
  TESSERA_FIELD(uint32_t, frame)
  TESSERA_FIELD(TextureId, hdr)
  TESSERA_FIELD(TextureId, display)
  TESSERA_FIELD(CulledList, culled)
  TESSERA_FIELD(PassUsesList, uses))
TESSERA_COMMAND(CreateTexture, 3,
  TESSERA_FIELD(NewId, id)
  TESSERA_FIELD(TextureDesc, desc))
TESSERA_COMMAND(CreateBuffer, 4,
  TESSERA_FIELD(NewId, id)
  TESSERA_FIELD(std::string, name)
  TESSERA_FIELD(uint64_t, size_bytes))
TESSERA_COMMAND(UploadTexture, 5,
  TESSERA_FIELD(TextureId, texture)
  TESSERA_FIELD(uint32_t, level)
  TESSERA_FIELD(uint32_t, layer)
  TESSERA_FIELD(Blob, texels))
TESSERA_COMMAND(UploadImage, 6,
  TESSERA_FIELD(TextureId, texture)
  TESSERA_FIELD(Blob, encoded))
TESSERA_COMMAND(GenerateMips, 7,
  TESSERA_FIELD(TextureId, texture))
TESSERA_COMMAND(UploadBuffer, 8,
  TESSERA_FIELD(BufferId, buffer)
  TESSERA_FIELD(uint64_t, offset_bytes)
  TESSERA_FIELD(Blob, data))
TESSERA_COMMAND(Destroy, 9,
  TESSERA_FIELD(AnyId, resource))
TESSERA_COMMAND(BeginRenderPass, 10,
  TESSERA_FIELD(RenderPassDesc, desc))
TESSERA_COMMAND(NextSubpass, 11, )
TESSERA_COMMAND(Draw, 12,
  TESSERA_FIELD(DrawCommand, draw))
TESSERA_COMMAND(EndRenderPass, 13, )
// Opcode 14 was version 1's Dispatch (a compute pass of one dispatch, with its name); retired in
// version 2 for the three compute-pass commands below. Never reuse it.
TESSERA_COMMAND(CopyTexture, 15,
  TESSERA_FIELD(TextureId, src)
  TESSERA_FIELD(TextureId, dst))
TESSERA_COMMAND(CopyBuffer, 16,
  TESSERA_FIELD(BufferId, src)
  TESSERA_FIELD(BufferId, dst)
  TESSERA_FIELD(uint64_t, src_offset_bytes)
  TESSERA_FIELD(uint64_t, dst_offset_bytes)
  TESSERA_FIELD(uint64_t, size_bytes))
TESSERA_COMMAND(Barrier, 17,
  TESSERA_FIELD(uint32_t, flags))
// Version 2: compute passes of several dispatches (Device::begin_compute_pass / dispatch / end_compute_pass).
TESSERA_COMMAND(BeginComputePass, 18,
  TESSERA_FIELD(std::string, name))
TESSERA_COMMAND(Dispatch, 19,
  TESSERA_FIELD(DispatchCommand, dispatch))
TESSERA_COMMAND(EndComputePass, 20, )
// Every level and layer of a texture set to one value outside passes (history textures start defined).
TESSERA_COMMAND(ClearTexture, 21,
  TESSERA_FIELD(TextureId, texture)
  TESSERA_FIELD(float, r)
  TESSERA_FIELD(float, g)
  TESSERA_FIELD(float, b)
  TESSERA_FIELD(float, a))
// Version 3: Vulkan captures (capture/: the layer VK_LAYER_TESSERA_capture; spirv/: the interpreter).
// A SPIR-V shader stage that draws name in their pipelines (stage 0 vertex, 1 fragment, 2 compute).
// `interface` is JSON: the descriptor (set, binding) of each Tessera binding slot (docs/vulkan-capture.md).
TESSERA_COMMAND(ShaderModule, 22,
  TESSERA_FIELD(std::string, name)
  TESSERA_FIELD(uint32_t, stage)
  TESSERA_FIELD(std::string, entry)
  TESSERA_FIELD(std::string, interface)
  TESSERA_FIELD(Blob, spirv))
// The application presented `image` (a swapchain image the trace rendered): `hdr` (RGBA32F) gets its
// linear colour, `display` (RGBA8_SRGB) its display bytes; `presented` holds the RGBA8 bytes the driver
// itself presented (the layer's readback, width x height), the reference the replay is compared with.
TESSERA_COMMAND(Present, 23,
  TESSERA_FIELD(uint32_t, frame)
  TESSERA_FIELD(TextureId, image)
  TESSERA_FIELD(TextureId, hdr)
  TESSERA_FIELD(TextureId, display)
  TESSERA_FIELD(uint32_t, width)
  TESSERA_FIELD(uint32_t, height)
  TESSERA_FIELD(Blob, presented))
// A draw with a scissor rectangle (DrawCommand::scissor, pixels [x0, x1) x [y0, y1)); draws without one
// stay Draw, so traces of everything but Vulkan captures with scissors are unchanged.
TESSERA_COMMAND(DrawScissored, 24,
  TESSERA_FIELD(DrawCommand, draw)
  TESSERA_FIELD(uint32_t, x0)
  TESSERA_FIELD(uint32_t, y0)
  TESSERA_FIELD(uint32_t, x1)
  TESSERA_FIELD(uint32_t, y1))
