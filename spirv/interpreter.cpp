// The SPIR-V interpreter: parse once, then run invocations over a per-thread register file.
// Values are flat arrays of 32-bit words (a matrix is its columns, a struct its members in order);
// pointers are three words (address space, offset, matrix layout). Each lane runs on its own program
// counter, so structured control flow needs no masks; a fragment quad's lanes meet at derivatives and
// implicit-LOD samples, which then see the four lanes' operands (as GPUs run quads in lockstep).
#define SPV_ENABLE_UTILITY_CODE
#include <spirv/unified1/GLSL.std.450.h>
#include <spirv/unified1/spirv.h>

#include <algorithm>
#include <atomic>
#include <bit>
#include <cmath>
#include <cstring>
#include <map>
#include <set>
#include <nlohmann/json.hpp>
#include <unordered_map>

#include "spirv/module.h"
#include "spirv/names.h"
#include "sim/vertex_stage.h"

namespace tessera::spirv {

namespace {

// kShared: the workgroup's shared memory (flat words, like kFlat); kImages: storage images (compute).
enum Space : uint32_t { kFlat = 0, kBuffer0 = 1, kPush = 1 + kMaxBufferBindings, kTextures, kInputs, kShared, kImages };

struct Type {
  enum Kind { Void, Bool, Int, Float, Vector, Matrix, Array, RuntimeArray, Struct, Pointer, Function, Image, Sampler, SampledImage } k = Void;
  uint32_t width = 32;
  bool sign = false;
  uint32_t elem = 0, count = 0;
  std::vector<uint32_t> members;
  uint32_t storage = 0;
  uint32_t words = 0;  // flattened register words
  uint32_t dim = 0, sampled = 0;  // images: SpvDim, and 2 for storage images
  bool arrayed = false;
  uint32_t array_stride = 0;
  std::vector<uint32_t> member_offset, member_mstride, member_word;
  std::vector<bool> member_row_major;
  std::vector<int> member_builtin;
};

Type make_type(Type::Kind k) {
  Type t;
  t.k = k;
  return t;
}

struct Inst {
  uint16_t op = 0, n = 0;  // opcode, operand words
  uint32_t at = 0;         // first operand word in Module::words
  uint32_t rtype = 0, rid = 0;
};

struct Var {
  uint32_t id, type, storage;  // type: the pointee
  int location = -1, component = 0, builtin = -1, set = -1, binding = -1, input_index = -1;
  uint32_t flat = 0;  // arena word offset (flat storage classes)
};

struct FunctionInfo {
  uint32_t first = 0;  // instruction index of its first OpLabel
  std::vector<uint32_t> params;
};

constexpr uint32_t kNone = 0xFFFFFFFFu;

}  // namespace

class Module {
 public:
  Module(const std::string& name, Stage stage, const std::string& entry, const std::string& interface, const std::vector<uint8_t>& bytes);

  std::string name;
  Stage stage;
  std::vector<uint32_t> words;
  std::vector<Inst> insts;
  std::vector<Type> types;           // by id
  std::vector<uint32_t> reg;         // register offset by id (kNone: none)
  std::vector<uint32_t> const_image;  // initial register file (constants and variable pointers)
  uint32_t reg_words = 0, arena_words = 0, shared_words = 0;
  uint32_t local_size[3] = {1, 1, 1};
  std::vector<uint32_t> label_at;    // instruction index of each label id
  std::unordered_map<uint32_t, FunctionInfo> functions;
  std::vector<Var> vars;
  uint32_t entry_fn = 0, glsl = kNone;
  std::vector<uint32_t> nonsemantic;
  bool early_fragment_tests = false, depth_replacing = false, discards = false;
  bool buffer_writes = false;            // stores or atomics reach a storage buffer
  uint32_t header_bytes = 64;
  ShaderCost cost;
  int max_location = -1;
  // Builtins' flat offsets (kNone when absent).
  uint32_t position = kNone, frag_depth = kNone;

  [[noreturn]] void fail(const std::string& what) const { throw InputError("SPIR-V shader '" + name + "': " + what); }
  const Type& type(uint32_t id) const {
    if (id >= types.size()) fail("type id " + std::to_string(id) + " out of range");
    return types[id];
  }
  const uint32_t* ops(const Inst& i) const { return words.data() + i.at; }
};

namespace {

float f32(uint32_t w) { return std::bit_cast<float>(w); }
uint32_t w32(float f) { return std::bit_cast<uint32_t>(f); }
int32_t i32(uint32_t w) { return int32_t(w); }

// Decorations collected before types are laid out.
struct Decor {
  std::map<uint32_t, std::vector<std::pair<uint32_t, uint32_t>>> on;                       // id -> (decoration, literal)
  std::map<std::pair<uint32_t, uint32_t>, std::vector<std::pair<uint32_t, uint32_t>>> member;  // (struct, member) -> ...
  int get(uint32_t id, uint32_t d) const {
    auto it = on.find(id);
    if (it == on.end()) return -1;
    for (auto& p : it->second)
      if (p.first == d) return int(p.second);
    return -1;
  }
  int get_member(uint32_t s, uint32_t m, uint32_t d) const {
    auto it = member.find({s, m});
    if (it == member.end()) return -1;
    for (auto& p : it->second)
      if (p.first == d) return int(p.second);
    return -1;
  }
};

bool capability_supported(uint32_t c) {
  switch (c) {
    case SpvCapabilityShader: case SpvCapabilityMatrix: case SpvCapabilitySampled1D: case SpvCapabilityImage1D:
    case SpvCapabilitySampledCubeArray: case SpvCapabilityImageQuery: case SpvCapabilityDerivativeControl:
    case SpvCapabilityInputAttachment: case SpvCapabilityMinLod: case SpvCapabilityClipDistance:
    case SpvCapabilityDemoteToHelperInvocation: case SpvCapabilityStorageImageExtendedFormats:
    case SpvCapabilityStorageImageReadWithoutFormat: case SpvCapabilityStorageImageWriteWithoutFormat:
      return true;
    default: return false;
  }
}

// Instructions the interpreter runs (function bodies); anything else is refused when the module loads.
bool op_supported(uint32_t op) {
  switch (op) {
    case SpvOpNop: case SpvOpUndef: case SpvOpLine: case SpvOpNoLine: case SpvOpName: case SpvOpMemberName:
    case SpvOpFunction: case SpvOpFunctionParameter: case SpvOpFunctionEnd: case SpvOpFunctionCall:
    case SpvOpVariable: case SpvOpLoad: case SpvOpStore: case SpvOpAccessChain: case SpvOpInBoundsAccessChain: case SpvOpCopyMemory:
    case SpvOpCompositeConstruct: case SpvOpCompositeExtract: case SpvOpCompositeInsert: case SpvOpVectorShuffle:
    case SpvOpVectorExtractDynamic: case SpvOpVectorInsertDynamic: case SpvOpCopyObject: case SpvOpTranspose:
    case SpvOpFAdd: case SpvOpFSub: case SpvOpFMul: case SpvOpFDiv: case SpvOpFNegate: case SpvOpFMod: case SpvOpFRem:
    case SpvOpVectorTimesScalar: case SpvOpMatrixTimesScalar: case SpvOpVectorTimesMatrix: case SpvOpMatrixTimesVector:
    case SpvOpMatrixTimesMatrix: case SpvOpOuterProduct: case SpvOpDot:
    case SpvOpIAdd: case SpvOpISub: case SpvOpIMul: case SpvOpSDiv: case SpvOpUDiv: case SpvOpSMod: case SpvOpUMod: case SpvOpSRem:
    case SpvOpSNegate: case SpvOpShiftLeftLogical: case SpvOpShiftRightLogical: case SpvOpShiftRightArithmetic:
    case SpvOpBitwiseAnd: case SpvOpBitwiseOr: case SpvOpBitwiseXor: case SpvOpNot:
    case SpvOpConvertFToS: case SpvOpConvertFToU: case SpvOpConvertSToF: case SpvOpConvertUToF: case SpvOpBitcast:
    case SpvOpFOrdEqual: case SpvOpFOrdNotEqual: case SpvOpFOrdLessThan: case SpvOpFOrdGreaterThan: case SpvOpFOrdLessThanEqual:
    case SpvOpFOrdGreaterThanEqual: case SpvOpFUnordEqual: case SpvOpFUnordNotEqual: case SpvOpFUnordLessThan:
    case SpvOpFUnordGreaterThan: case SpvOpFUnordLessThanEqual: case SpvOpFUnordGreaterThanEqual:
    case SpvOpIEqual: case SpvOpINotEqual: case SpvOpSLessThan: case SpvOpSGreaterThan: case SpvOpSLessThanEqual:
    case SpvOpSGreaterThanEqual: case SpvOpULessThan: case SpvOpUGreaterThan: case SpvOpULessThanEqual: case SpvOpUGreaterThanEqual:
    case SpvOpLogicalAnd: case SpvOpLogicalOr: case SpvOpLogicalNot: case SpvOpLogicalEqual: case SpvOpLogicalNotEqual:
    case SpvOpSelect: case SpvOpAny: case SpvOpAll: case SpvOpIsNan: case SpvOpIsInf:
    case SpvOpLabel: case SpvOpBranch: case SpvOpBranchConditional: case SpvOpSwitch: case SpvOpSelectionMerge: case SpvOpLoopMerge:
    case SpvOpReturn: case SpvOpReturnValue: case SpvOpKill: case SpvOpTerminateInvocation: case SpvOpDemoteToHelperInvocation:
    case SpvOpUnreachable: case SpvOpPhi:
    case SpvOpDPdx: case SpvOpDPdy: case SpvOpFwidth: case SpvOpDPdxFine: case SpvOpDPdyFine: case SpvOpFwidthFine:
    case SpvOpDPdxCoarse: case SpvOpDPdyCoarse: case SpvOpFwidthCoarse:
    case SpvOpSampledImage: case SpvOpImage: case SpvOpImageSampleImplicitLod: case SpvOpImageSampleExplicitLod:
    case SpvOpImageFetch: case SpvOpImageRead: case SpvOpImageQuerySizeLod: case SpvOpImageQuerySize: case SpvOpImageQueryLevels:
    case SpvOpExtInst:
    case SpvOpControlBarrier: case SpvOpMemoryBarrier: case SpvOpImageWrite:
    case SpvOpAtomicLoad: case SpvOpAtomicStore: case SpvOpAtomicExchange: case SpvOpAtomicCompareExchange:
    case SpvOpAtomicIIncrement: case SpvOpAtomicIDecrement: case SpvOpAtomicIAdd: case SpvOpAtomicISub:
    case SpvOpAtomicSMin: case SpvOpAtomicUMin: case SpvOpAtomicSMax: case SpvOpAtomicUMax:
    case SpvOpAtomicAnd: case SpvOpAtomicOr: case SpvOpAtomicXor:
      return true;
    default: return false;
  }
}

bool is_sync(uint32_t op) {
  switch (op) {
    case SpvOpDPdx: case SpvOpDPdy: case SpvOpFwidth: case SpvOpDPdxFine: case SpvOpDPdyFine: case SpvOpFwidthFine:
    case SpvOpDPdxCoarse: case SpvOpDPdyCoarse: case SpvOpFwidthCoarse: case SpvOpImageSampleImplicitLod:
    case SpvOpControlBarrier:  // compute: the workgroup's invocations meet here
      return true;
    default: return false;
  }
}

bool glsl_supported(uint32_t e) {
  switch (e) {
    case GLSLstd450Round: case GLSLstd450RoundEven: case GLSLstd450Trunc: case GLSLstd450FAbs: case GLSLstd450SAbs:
    case GLSLstd450FSign: case GLSLstd450SSign: case GLSLstd450Floor: case GLSLstd450Ceil: case GLSLstd450Fract:
    case GLSLstd450Radians: case GLSLstd450Degrees: case GLSLstd450Sin: case GLSLstd450Cos: case GLSLstd450Tan:
    case GLSLstd450Asin: case GLSLstd450Acos: case GLSLstd450Atan: case GLSLstd450Atan2: case GLSLstd450Pow:
    case GLSLstd450Exp: case GLSLstd450Log: case GLSLstd450Exp2: case GLSLstd450Log2: case GLSLstd450Sqrt:
    case GLSLstd450InverseSqrt: case GLSLstd450FMin: case GLSLstd450UMin: case GLSLstd450SMin: case GLSLstd450FMax:
    case GLSLstd450UMax: case GLSLstd450SMax: case GLSLstd450FClamp: case GLSLstd450UClamp: case GLSLstd450SClamp:
    case GLSLstd450FMix: case GLSLstd450Step: case GLSLstd450SmoothStep: case GLSLstd450Fma: case GLSLstd450Length:
    case GLSLstd450Distance: case GLSLstd450Cross: case GLSLstd450Normalize: case GLSLstd450FaceForward:
    case GLSLstd450Reflect: case GLSLstd450NMin: case GLSLstd450NMax: case GLSLstd450NClamp: case GLSLstd450Sinh:
    case GLSLstd450Cosh: case GLSLstd450Tanh:
      return true;
    default: return false;
  }
}

}  // namespace

Module::Module(const std::string& nm, Stage st, const std::string& entry, const std::string& interface, const std::vector<uint8_t>& bytes)
    : name(nm), stage(st) {
  if (bytes.size() % 4 || bytes.size() < 20) fail("not a SPIR-V module (" + std::to_string(bytes.size()) + " bytes)");
  words.resize(bytes.size() / 4);
  std::memcpy(words.data(), bytes.data(), bytes.size());
  if (words[0] != SpvMagicNumber) fail("bad magic number");
  const uint32_t bound = words[3];
  if (bound > (1u << 22)) fail("id bound " + std::to_string(bound) + " is implausible");
  types.resize(bound);
  reg.assign(bound, kNone);
  label_at.assign(bound, kNone);
  // The interface: which descriptor each buffer and texture slot holds.
  std::map<std::pair<int, int>, int> buffer_slot, texture_slot, image_slot;
  std::set<uint32_t> storage_pointers;  // ids of pointers into storage buffers, for buffer_writes
  try {
    const nlohmann::json j = nlohmann::json::parse(interface);
    header_bytes = j.value("header_bytes", 64u);
    int k = 0;
    for (const auto& b : j.at("buffers")) {
      if (b.at(2).get<int>() == 0) buffer_slot[{b.at(0).get<int>(), b.at(1).get<int>()}] = k;
      ++k;
    }
    k = 0;
    for (const auto& t : j.at("textures")) {
      if (t.at(2).get<int>() == 0) texture_slot[{t.at(0).get<int>(), t.at(1).get<int>()}] = k;
      ++k;
    }
    k = 0;
    if (j.contains("images"))  // storage images (compute), numbered like textures
      for (const auto& t : j.at("images")) {
        if (t.at(2).get<int>() == 0) image_slot[{t.at(0).get<int>(), t.at(1).get<int>()}] = k;
        ++k;
      }
  } catch (const nlohmann::json::exception& e) {
    fail(std::string("bad interface description (") + e.what() + ")");
  }

  Decor dec;
  std::vector<std::pair<uint32_t, uint32_t>> pending_types;  // struct ids laid out after decorations
  std::string entry_found;
  uint32_t model = kNone;
  std::unordered_map<uint32_t, uint32_t> const_words;  // register words of each constant
  uint32_t current_fn = 0;
  bool in_function = false;
  // Pass 1: instructions.
  for (size_t p = 5; p < words.size();) {
    const uint32_t w0 = words[p];
    const uint16_t op = uint16_t(w0 & 0xFFFF), n = uint16_t(w0 >> 16);
    if (n == 0 || p + n > words.size()) fail("truncated instruction at word " + std::to_string(p));
    Inst in;
    in.op = op;
    in.n = uint16_t(n - 1);
    in.at = uint32_t(p + 1);
    const uint32_t* o = words.data() + p + 1;
    bool has_type = false, has_result = false;
    SpvHasResultAndType(SpvOp(op), &has_result, &has_type);
    if (has_type) in.rtype = o[0];
    if (has_result) in.rid = o[has_type ? 1 : 0];
    if (has_result && in.rid >= bound) fail("result id above the bound");
    auto str = [&](uint32_t from) { return std::string(reinterpret_cast<const char*>(o + from)); };
    switch (op) {
      case SpvOpCapability:
        if (!capability_supported(o[0])) fail("capability " + capability_name(o[0]) + " is not supported");
        break;
      case SpvOpExtension: {
        const std::string e = str(0);
        if (e != "SPV_KHR_non_semantic_info" && e != "SPV_KHR_terminate_invocation" && e != "SPV_EXT_demote_to_helper_invocation")
          fail("extension " + e + " is not supported");
        break;
      }
      case SpvOpExtInstImport: {
        const std::string e = str(1);
        if (e == "GLSL.std.450") glsl = o[0];
        else if (e.rfind("NonSemantic.", 0) == 0) nonsemantic.push_back(o[0]);
        else fail("extended instruction set " + e + " is not supported");
        break;
      }
      case SpvOpEntryPoint:
        if (str(2) == entry && entry_found.empty()) {
          entry_found = entry;
          entry_fn = o[1];
          model = o[0];
        }
        break;
      case SpvOpExecutionMode:
        if (o[0] == entry_fn || entry_fn == 0) {
          if (o[1] == SpvExecutionModeEarlyFragmentTests) early_fragment_tests = true;
          if (o[1] == SpvExecutionModeDepthReplacing) depth_replacing = true;
          if (o[1] == SpvExecutionModeOriginLowerLeft) fail("execution mode OriginLowerLeft is not supported");
          if (o[1] == SpvExecutionModeLocalSize) local_size[0] = o[2], local_size[1] = o[3], local_size[2] = o[4];
          if (o[1] == SpvExecutionModeLocalSizeId) fail("execution mode LocalSizeId is not supported");
        }
        break;
      case SpvOpDecorate:
        dec.on[o[0]].push_back({o[1], n > 3 ? o[2] : 0});
        break;
      case SpvOpMemberDecorate:
        dec.member[{o[0], o[1]}].push_back({o[2], n > 4 ? o[3] : 0});
        break;
      case SpvOpTypeVoid: types[o[0]].k = Type::Void; break;
      case SpvOpTypeBool: types[o[0]].k = Type::Bool, types[o[0]].words = 1; break;
      case SpvOpTypeInt:
        if (o[1] != 32) fail(std::to_string(o[1]) + "-bit integers are not supported");
        types[o[0]].k = Type::Int, types[o[0]].sign = o[2], types[o[0]].words = 1;
        break;
      case SpvOpTypeFloat:
        if (o[1] != 32) fail(std::to_string(o[1]) + "-bit floats are not supported");
        types[o[0]].k = Type::Float, types[o[0]].words = 1;
        break;
      case SpvOpTypeVector: types[o[0]] = make_type(Type::Vector); types[o[0]].elem = o[1], types[o[0]].count = o[2], types[o[0]].words = o[2]; break;
      case SpvOpTypeMatrix:
        types[o[0]] = make_type(Type::Matrix);
        types[o[0]].elem = o[1], types[o[0]].count = o[2], types[o[0]].words = o[2] * type(o[1]).words;
        break;
      case SpvOpTypeImage: types[o[0]] = make_type(Type::Image); types[o[0]].dim = o[2], types[o[0]].arrayed = o[4], types[o[0]].sampled = o[6], types[o[0]].elem = o[1], types[o[0]].words = 1; break;
      case SpvOpTypeSampler: types[o[0]] = make_type(Type::Sampler); types[o[0]].words = 1; break;
      case SpvOpTypeSampledImage: types[o[0]] = make_type(Type::SampledImage); types[o[0]].elem = o[1], types[o[0]].words = 1; break;
      case SpvOpTypeArray: {
        Type& t = types[o[0]];
        t = make_type(Type::Array);
        t.elem = o[1];
        if (reg[o[2]] == kNone) fail("array length is not a constant");
        t.count = const_image[reg[o[2]]];
        t.words = t.count * type(o[1]).words;
        t.array_stride = uint32_t(std::max(0, dec.get(o[0], SpvDecorationArrayStride)));
        break;
      }
      case SpvOpTypeRuntimeArray: {
        Type& t = types[o[0]];
        t = make_type(Type::RuntimeArray);
        t.elem = o[1];
        t.array_stride = uint32_t(std::max(0, dec.get(o[0], SpvDecorationArrayStride)));
        break;
      }
      case SpvOpTypeStruct: {
        Type& t = types[o[0]];
        t = make_type(Type::Struct);
        for (uint32_t m = 1; m + 1 < n; ++m) {
          t.members.push_back(o[m]);
          t.member_word.push_back(t.words);
          t.words += types[o[m]].words;
          t.member_offset.push_back(uint32_t(std::max(0, dec.get_member(o[0], m - 1, SpvDecorationOffset))));
          t.member_mstride.push_back(uint32_t(std::max(0, dec.get_member(o[0], m - 1, SpvDecorationMatrixStride))));
          t.member_row_major.push_back(dec.get_member(o[0], m - 1, SpvDecorationRowMajor) >= 0);
          t.member_builtin.push_back(dec.get_member(o[0], m - 1, SpvDecorationBuiltIn));
        }
        break;
      }
      case SpvOpTypePointer: types[o[0]] = make_type(Type::Pointer); types[o[0]].storage = o[1], types[o[0]].elem = o[2], types[o[0]].words = 3; break;
      case SpvOpTypeFunction: types[o[0]] = make_type(Type::Function); break;
      case SpvOpTypeForwardPointer: break;
      case SpvOpConstant: case SpvOpSpecConstant: case SpvOpConstantTrue: case SpvOpConstantFalse: case SpvOpSpecConstantTrue:
      case SpvOpSpecConstantFalse: case SpvOpConstantComposite: case SpvOpSpecConstantComposite: case SpvOpConstantNull: case SpvOpUndef: {
        if (in_function && op == SpvOpUndef) break;  // a function's undef gets a register below
        const uint32_t words_n = type(o[0]).words;
        reg[o[1]] = uint32_t(const_image.size());
        const_image.resize(const_image.size() + words_n, 0);
        uint32_t* dst = const_image.data() + reg[o[1]];
        if (op == SpvOpConstant || op == SpvOpSpecConstant) dst[0] = o[2];
        if (op == SpvOpConstantTrue || op == SpvOpSpecConstantTrue) dst[0] = 1;
        if (op == SpvOpConstantComposite || op == SpvOpSpecConstantComposite) {
          // Constituents are constants defined earlier: a composite's words are theirs in order.
          uint32_t at = 0;
          for (uint32_t k = 2; k + 1 < n; ++k) {
            const uint32_t c = o[k];
            if (reg[c] == kNone || !const_words.count(c)) fail("constant composite of a non-constant");
            std::memcpy(dst + at, const_image.data() + reg[c], const_words[c] * 4);
            at += const_words[c];
          }
        }
        const_words[o[1]] = words_n;
        break;
      }
      case SpvOpVariable:
        if (!in_function) {
          Var v{o[1], type(o[0]).elem, o[2]};
          vars.push_back(v);
          if (o[2] == SpvStorageClassStorageBuffer || o[2] == SpvStorageClassUniform) storage_pointers.insert(o[1]);
        }
        break;
      case SpvOpAccessChain: case SpvOpInBoundsAccessChain:
        if (storage_pointers.count(o[2])) storage_pointers.insert(o[1]);
        break;
      case SpvOpStore: case SpvOpAtomicStore:
        if (storage_pointers.count(o[0])) buffer_writes = true;
        break;
      case SpvOpAtomicExchange: case SpvOpAtomicCompareExchange: case SpvOpAtomicIIncrement: case SpvOpAtomicIDecrement:
      case SpvOpAtomicIAdd: case SpvOpAtomicISub: case SpvOpAtomicSMin: case SpvOpAtomicUMin: case SpvOpAtomicSMax:
      case SpvOpAtomicUMax: case SpvOpAtomicAnd: case SpvOpAtomicOr: case SpvOpAtomicXor:
        if (storage_pointers.count(o[2])) buffer_writes = true;
        break;
      case SpvOpFunction:
        in_function = true;
        current_fn = o[1];
        functions[current_fn];
        break;
      case SpvOpFunctionParameter: functions[current_fn].params.push_back(o[1]); break;
      case SpvOpLabel:
        label_at[o[0]] = uint32_t(insts.size());
        if (functions[current_fn].first == 0) functions[current_fn].first = uint32_t(insts.size());
        break;
      case SpvOpFunctionEnd: in_function = false; break;
      default: break;
    }
    if (in_function || op == SpvOpFunctionEnd) {
      if (!op_supported(op)) fail("instruction " + op_name(op) + " is not supported");
      if (op == SpvOpExtInst) {
        const uint32_t set = o[2];
        if (set == glsl) {
          if (!glsl_supported(o[3])) fail("GLSL.std.450 instruction " + std::to_string(o[3]) + " is not supported");
        } else if (std::find(nonsemantic.begin(), nonsemantic.end(), set) == nonsemantic.end()) {
          fail("extended instruction of an unknown set");
        }
      }
      if (op == SpvOpKill || op == SpvOpTerminateInvocation || op == SpvOpDemoteToHelperInvocation) discards = true;
      insts.push_back(in);
    }
    p += n;
  }
  if (entry_found.empty()) fail("no entry point '" + entry + "'");
  const uint32_t want_model = stage == Stage::Vertex ? SpvExecutionModelVertex : stage == Stage::Fragment ? SpvExecutionModelFragment : SpvExecutionModelGLCompute;
  if (model != want_model) fail("entry point '" + entry + "' is not a " + (stage == Stage::Vertex ? "vertex" : stage == Stage::Fragment ? "fragment" : "compute") + " shader");
  if (stage == Stage::Compute && uint64_t(local_size[0]) * local_size[1] * local_size[2] > 1024)
    fail("workgroup of " + std::to_string(uint64_t(local_size[0]) * local_size[1] * local_size[2]) + " invocations (at most 1024)");

  // Registers: constants first (their image), then every other result.
  reg_words = uint32_t(const_image.size());
  for (const Inst& i : insts) {
    if (!i.rid || i.op == SpvOpLabel || i.op == SpvOpFunction || reg[i.rid] != kNone) continue;
    reg[i.rid] = reg_words;
    reg_words += std::max(1u, type(i.rtype).words);
  }
  for (auto& [id, f] : functions)
    for (uint32_t p : f.params)
      if (reg[p] == kNone) fail("parameter without a register");
  // Variables: pointer values are constants; flat ones get arena space.
  auto new_pointer = [&](uint32_t id, uint32_t space, uint32_t offset) {
    if (reg[id] == kNone) reg[id] = reg_words, reg_words += 3;
    if (const_image.size() < reg_words) const_image.resize(reg_words, 0);
    const_image[reg[id]] = space;
    const_image[reg[id] + 1] = offset;
    const_image[reg[id] + 2] = 0;
  };
  const_image.resize(reg_words, 0);
  for (Var& v : vars) {
    v.location = dec.get(v.id, SpvDecorationLocation);
    v.component = std::max(0, dec.get(v.id, SpvDecorationComponent));
    v.builtin = dec.get(v.id, SpvDecorationBuiltIn);
    v.set = dec.get(v.id, SpvDecorationDescriptorSet);
    v.binding = dec.get(v.id, SpvDecorationBinding);
    v.input_index = dec.get(v.id, SpvDecorationInputAttachmentIndex);
    switch (v.storage) {
      case SpvStorageClassInput: case SpvStorageClassOutput: case SpvStorageClassPrivate: case SpvStorageClassFunction:
        v.flat = arena_words;
        arena_words += type(v.type).words;
        new_pointer(v.id, kFlat, v.flat);
        break;
      case SpvStorageClassWorkgroup:  // one copy per workgroup
        if (stage != Stage::Compute) fail("workgroup memory outside a compute shader");
        v.flat = shared_words;
        shared_words += type(v.type).words;
        new_pointer(v.id, kShared, v.flat);
        break;
      case SpvStorageClassUniform: case SpvStorageClassStorageBuffer: {
        auto it = buffer_slot.find({v.set, v.binding});
        if (it == buffer_slot.end()) fail("buffer at set " + std::to_string(v.set) + " binding " + std::to_string(v.binding) + " is not in the pipeline layout");
        if (type(v.type).k == Type::Array) fail("arrays of buffer blocks are not supported yet");
        new_pointer(v.id, kBuffer0 + uint32_t(it->second), 0);
        break;
      }
      case SpvStorageClassPushConstant: new_pointer(v.id, kPush, 0); break;
      case SpvStorageClassUniformConstant: {
        if (v.input_index >= 0) {
          new_pointer(v.id, kInputs, uint32_t(v.input_index));
          break;
        }
        const Type& t = type(v.type);
        const Type& base = t.k == Type::Array ? type(t.elem) : t;
        if (base.k == Type::Sampler) {
          new_pointer(v.id, kTextures, 0);  // separate samplers: the texture slot's sampler is used
          break;
        }
        if (base.k == Type::Image && base.sampled == 2) {
          auto im = image_slot.find({v.set, v.binding});
          if (im == image_slot.end()) fail("storage image at set " + std::to_string(v.set) + " binding " + std::to_string(v.binding) + " is not in the pipeline layout");
          new_pointer(v.id, kImages, uint32_t(im->second));
          break;
        }
        auto it = texture_slot.find({v.set, v.binding});
        if (it == texture_slot.end()) fail("image at set " + std::to_string(v.set) + " binding " + std::to_string(v.binding) + " is not a sampled image of the pipeline layout");
        new_pointer(v.id, kTextures, uint32_t(it->second));
        break;
      }
      default: fail("storage class " + std::to_string(v.storage) + " is not supported");
    }
    const Type& t = type(v.type);
    if (v.storage == SpvStorageClassOutput || v.storage == SpvStorageClassInput) {
      if (v.builtin == SpvBuiltInPosition && v.storage == SpvStorageClassOutput) position = v.flat;
      if (v.builtin == SpvBuiltInFragDepth) frag_depth = v.flat;
      if (t.k == Type::Struct)
        for (size_t m = 0; m < t.members.size(); ++m)
          if (t.member_builtin[m] == SpvBuiltInPosition && v.storage == SpvStorageClassOutput) position = v.flat + t.member_word[m];
      if (v.location >= 0) {
        const uint32_t locs = t.k == Type::Matrix ? t.count : t.k == Type::Array ? t.count * (type(t.elem).k == Type::Matrix ? type(t.elem).count : 1) : 1;
        max_location = std::max(max_location, v.location + int(locs) - 1);
      }
    }
  }
  // Function-scope variables: arena space too (no recursion in shaders, so one slot per variable).
  for (const Inst& i : insts)
    if (i.op == SpvOpVariable) {
      const uint32_t* o = ops(i);
      if (o[2] != SpvStorageClassFunction) fail("a function variable of storage class " + std::to_string(o[2]));
      const uint32_t w = type(type(o[0]).elem).words;
      const uint32_t flat = arena_words;
      arena_words += w;
      const_image[reg[o[1]]] = kFlat;
      const_image[reg[o[1]] + 1] = flat;
      const_image[reg[o[1]] + 2] = 0;
    }
  if (stage == Stage::Vertex && position == kNone) fail("vertex shader without a Position output");
  if (max_location * 4 + 3 >= kMaxVaryings) fail("varyings beyond location " + std::to_string(kMaxVaryings / 4 - 1));
  if (!functions.count(entry_fn)) fail("entry point function missing");

  // The cost annotation: the static instruction mix (a loop's body counted once).
  for (const Inst& i : insts) {
    const uint32_t n = i.rtype ? std::max(1u, type(i.rtype).words) : 0;
    switch (i.op) {
      case SpvOpFAdd: case SpvOpFSub: case SpvOpFMul: case SpvOpFDiv: case SpvOpFNegate: case SpvOpFMod: case SpvOpFRem:
      case SpvOpVectorTimesScalar: case SpvOpMatrixTimesScalar: case SpvOpIAdd: case SpvOpISub: case SpvOpIMul:
      case SpvOpFOrdLessThan: case SpvOpFOrdGreaterThan: case SpvOpFOrdLessThanEqual: case SpvOpFOrdGreaterThanEqual:
      case SpvOpSelect: case SpvOpConvertFToS: case SpvOpConvertSToF: case SpvOpConvertUToF: case SpvOpConvertFToU:
      case SpvOpDPdx: case SpvOpDPdy: case SpvOpFwidth: case SpvOpDPdxFine: case SpvOpDPdyFine: case SpvOpDPdxCoarse: case SpvOpDPdyCoarse:
        cost.alu_ops += n;
        break;
      case SpvOpDot: cost.alu_ops += type(type(ops(i)[2]).k == Type::Vector ? ops(i)[2] : i.rtype).count; break;
      case SpvOpMatrixTimesVector: case SpvOpVectorTimesMatrix: cost.alu_ops += n * n; break;
      case SpvOpMatrixTimesMatrix: cost.alu_ops += n * 4; break;
      case SpvOpExtInst: cost.alu_ops += n * 2; break;
      case SpvOpImageSampleImplicitLod: case SpvOpImageSampleExplicitLod: case SpvOpImageFetch: cost.texture_samples += 1; break;
      case SpvOpAtomicIAdd: case SpvOpAtomicISub: case SpvOpAtomicSMin: case SpvOpAtomicUMin: case SpvOpAtomicSMax: case SpvOpAtomicUMax:
      case SpvOpAtomicAnd: case SpvOpAtomicOr: case SpvOpAtomicXor: case SpvOpAtomicExchange: case SpvOpAtomicCompareExchange:
      case SpvOpAtomicIIncrement: case SpvOpAtomicIDecrement:
        cost.alu_ops += 1;
        break;
      default: break;
    }
  }
  cost.varyings = uint32_t(std::max(0, max_location + 1) * 4);
}

// ---- execution ----

namespace {

struct Frame {
  uint32_t ret_pc, result, cur, prev;
};

struct Lane {
  std::vector<uint32_t> r, mem;
  uint32_t pc = 0, cur = 0, prev = 0;
  std::vector<Frame> stack;
  bool done = false, killed = false, at_sync = false;
};

// What an invocation can reach: resources, and the quad's samplers.
struct Env {
  const ShaderResources* res = nullptr;
  SampleContext* sampling = nullptr;
  const FragmentQuad* quad = nullptr;
  int lane = 0;
  const ComputeContext* cc = nullptr;  // compute: storage buffers and images
  uint32_t* shared = nullptr;          // compute: the workgroup's shared memory
};

class Exec {
 public:
  explicit Exec(const Module& m) : M(m) {}
  const Module& M;

  void reset(Lane& L) const {
    if (L.r.size() != M.reg_words) {
      L.r.assign(M.reg_words, 0);
      std::memcpy(L.r.data(), M.const_image.data(), M.const_image.size() * 4);
    }
    L.mem.assign(M.arena_words, 0);
    L.pc = M.functions.at(M.entry_fn).first;
    L.cur = M.ops(M.insts[L.pc])[0];
    L.prev = 0;
    L.stack.clear();
    L.done = L.killed = L.at_sync = false;
  }

  uint32_t* R(Lane& L, uint32_t id) const { return L.r.data() + M.reg[id]; }
  const Type& T(uint32_t id) const { return M.types[id]; }

  // Buffer bytes of a space, with the slot's descriptor offset applied.
  // `address`, when given, receives the virtual address of a buffer slot's returned byte 0 (push
  // constants: none).
  const uint8_t* space_bytes(uint32_t space, const Env& e, size_t& size, uint64_t* address = nullptr) const {
    const ShaderResources& res = *e.res;
    if (space == kPush) {
      size = res.uniform_bytes > M.header_bytes ? res.uniform_bytes - M.header_bytes : 0;
      return res.uniforms + M.header_bytes;
    }
    const uint32_t slot = space - kBuffer0;
    const Buffer* b = e.cc && e.cc->rw_buffers[slot] ? e.cc->rw_buffers[slot] : res.buffers[slot];
    if (!b) M.fail("buffer slot " + std::to_string(slot) + " is not bound");
    uint32_t off = 0;
    if (res.uniform_bytes >= 64) std::memcpy(&off, res.uniforms + 32 + 4 * slot, 4);
    if (off > b->bytes.size()) off = uint32_t(b->bytes.size());
    size = b->bytes.size() - off;
    if (address) *address = b->base_address + off;
    return b->bytes.data() + off;
  }

  // A storage buffer's writable bytes, with the slot's descriptor offset applied: a dispatch's rw_buffers
  // slot, or a draw's buffer slot (vertex and fragment shaders' stores and atomics write the device's
  // buffer itself, which the draw's resources point at). `address`, when given, receives the virtual
  // address of the returned byte 0 (Buffer::base_address + the descriptor offset).
  uint8_t* space_bytes_rw(uint32_t space, const Env& e, size_t& size, uint64_t* address = nullptr) const {
    const uint32_t slot = space - kBuffer0;
    if (space < kBuffer0 || slot >= uint32_t(kMaxBufferBindings)) M.fail("a store to a buffer that is not a storage buffer");
    Buffer* b = e.cc ? e.cc->rw_buffers[slot] : const_cast<Buffer*>(e.res->buffers[slot]);
    if (!b) M.fail("a store to buffer slot " + std::to_string(slot) + ", which is not bound to a storage buffer");
    uint32_t off = 0;
    if (e.res->uniform_bytes >= 64) std::memcpy(&off, e.res->uniforms + 32 + 4 * slot, 4);
    if (off > b->bytes.size()) off = uint32_t(b->bytes.size());
    size = b->bytes.size() - off;
    if (address) *address = b->base_address + off;
    return b->bytes.data() + off;
  }

  // The buffer words a load read or a store wrote (in range): their count, and their addresses to the
  // read or write sink in batches of 4-B accesses.
  template <bool kWrite> struct BufferWords {
    TexelSink* sink = nullptr;
    uint64_t base_address = 0, words = 0;
    uint32_t n = 0;
    uint64_t batch[32];
    void add(uint64_t off) {
      ++words;
      if (!sink) return;
      batch[n++] = base_address + off;
      if (n == 32) flush();
    }
    void flush() {
      if (n) kWrite ? sink->on_buffer_writes(batch, n, 4) : sink->on_buffer_reads(batch, n, 4);
      n = 0;
    }
  };
  using WrittenWords = BufferWords<true>;
  using ReadWords = BufferWords<false>;

  // The inverse of load_buffer: writes through the explicit layout; writes past the buffer are dropped
  // (robust access), and the others noted in `written`.
  void store_buffer(uint32_t type, uint8_t* base, size_t size, uint64_t off, uint32_t mstride, bool row_major, const uint32_t* in,
                    WrittenWords& written) const {
    const Type& t = T(type);
    auto word = [&](uint64_t at, uint32_t v) {
      if (at + 4 <= size) std::memcpy(base + at, &v, 4), written.add(at);
    };
    switch (t.k) {
      case Type::Bool: case Type::Int: case Type::Float: word(off, in[0]); break;
      case Type::Vector:
        for (uint32_t i = 0; i < t.count; ++i) word(off + 4 * i, in[i]);
        break;
      case Type::Matrix: {
        const uint32_t rows = T(t.elem).count;
        const uint32_t stride = mstride ? mstride : 4 * (row_major ? t.count : rows);
        for (uint32_t c = 0; c < t.count; ++c)
          for (uint32_t r = 0; r < rows; ++r) word(row_major ? off + r * stride + 4 * c : off + c * stride + 4 * r, in[c * rows + r]);
        break;
      }
      case Type::Array: {
        const uint32_t ew = T(t.elem).words;
        for (uint32_t i = 0; i < t.count; ++i) store_buffer(t.elem, base, size, off + uint64_t(i) * t.array_stride, mstride, row_major, in + i * ew, written);
        break;
      }
      case Type::Struct:
        for (size_t m = 0; m < t.members.size(); ++m)
          store_buffer(t.members[m], base, size, off + t.member_offset[m], t.member_mstride[m], t.member_row_major[m], in + t.member_word[m], written);
        break;
      default: M.fail("store of an unsupported type to a buffer");
    }
  }

  void load_buffer(uint32_t type, const uint8_t* base, size_t size, uint64_t off, uint32_t mstride, bool row_major, uint32_t* out,
                   ReadWords& read) const {
    const Type& t = T(type);
    auto word = [&](uint64_t at) {
      uint32_t v = 0;
      if (at + 4 <= size) std::memcpy(&v, base + at, 4), read.add(at);  // out of range reads 0 (robust access)
      return v;
    };
    switch (t.k) {
      case Type::Bool: out[0] = word(off) != 0; break;
      case Type::Int: case Type::Float: out[0] = word(off); break;
      case Type::Vector:
        for (uint32_t i = 0; i < t.count; ++i) out[i] = word(off + 4 * i);
        break;
      case Type::Matrix: {
        const uint32_t rows = T(t.elem).count;
        const uint32_t stride = mstride ? mstride : 4 * (row_major ? t.count : rows);
        for (uint32_t c = 0; c < t.count; ++c)
          for (uint32_t r = 0; r < rows; ++r) out[c * rows + r] = row_major ? word(off + r * stride + 4 * c) : word(off + c * stride + 4 * r);
        break;
      }
      case Type::Array: {
        const uint32_t ew = T(t.elem).words;
        for (uint32_t i = 0; i < t.count; ++i) load_buffer(t.elem, base, size, off + uint64_t(i) * t.array_stride, mstride, row_major, out + i * ew, read);
        break;
      }
      case Type::Struct:
        for (size_t m = 0; m < t.members.size(); ++m)
          load_buffer(t.members[m], base, size, off + t.member_offset[m], t.member_mstride[m], t.member_row_major[m], out + t.member_word[m], read);
        break;
      default: M.fail("load of an unsupported type from a buffer");
    }
  }

  // Walks an access chain from a pointer of pointee `type`; returns the result's pointee type.
  void access_chain(Lane& L, const uint32_t* base_ptr, uint32_t type, const uint32_t* idx, uint32_t n, uint32_t* out) const {
    uint32_t space = base_ptr[0], off = base_ptr[1], layout = base_ptr[2];
    const bool flat = space == kFlat || space == kShared;
    for (uint32_t k = 0; k < n; ++k) {
      const uint32_t i = R(L, idx[k])[0];
      const Type& t = T(type);
      switch (t.k) {
        case Type::Struct:
          if (i >= t.members.size()) M.fail("access chain past a struct");
          off += flat ? t.member_word[i] : t.member_offset[i];
          layout = t.member_mstride[i] << 1 | (t.member_row_major[i] ? 1u : 0u);
          type = t.members[i];
          break;
        case Type::Array: case Type::RuntimeArray:
          off += flat || space >= kTextures ? i * T(t.elem).words : i * t.array_stride;
          type = t.elem;
          break;
        case Type::Matrix: {
          const uint32_t rows = T(t.elem).count;
          if (flat) off += i * rows;
          else if (layout & 1) off += 4 * i;  // row-major column: a strided vector, see load_buffer
          else off += i * ((layout >> 1) ? (layout >> 1) : 4 * rows);
          type = t.elem;
          break;
        }
        case Type::Vector: off += flat ? i : 4 * i; type = t.elem; break;
        default: M.fail("access chain into a scalar");
      }
    }
    if ((layout & 1) && !flat && T(type).k == Type::Vector) M.fail("a column of a row-major matrix is not supported yet");
    out[0] = space, out[1] = off, out[2] = layout;
  }

  void load(Lane& L, const uint32_t* p, uint32_t type, uint32_t* out, const Env& e) const {
    const uint32_t words = T(type).words;
    if (p[0] == kFlat) {
      std::memcpy(out, L.mem.data() + p[1], words * 4);
    } else if (p[0] == kShared) {
      std::memcpy(out, e.shared + p[1], words * 4);
    } else if (p[0] == kTextures || p[0] == kInputs || p[0] == kImages) {
      out[0] = p[1];
    } else {
      // Uniform- and storage-buffer loads count 4 B per word that reached the buffer (helper lanes too:
      // they run loads) and report its address (fragment quads, compute chunks and, through its log, the
      // vertex stage); push constants and the draw's uniform block are fetched per draw by the models instead.
      size_t size;
      ReadWords read;
      Counters* c = p[0] == kPush ? nullptr : buffer_counters(e);
      const uint8_t* b = space_bytes(p[0], e, size, &read.base_address);
      if (c) read.sink = read_sink(e);
      load_buffer(type, b, size, p[1], p[2] >> 1, p[2] & 1, out, read);
      read.flush();
      if (c) c->buffer_bytes_read += 4 * read.words;
    }
  }

  // A fragment quad's helper lanes (not covered, or demoted) must not write memory (Vulkan: stores and
  // atomics of helper invocations have no effect).
  static bool helper(const Env& e) { return e.quad && !(e.quad->live >> e.lane & 1); }

  void store(Lane& L, const uint32_t* p, uint32_t type, const uint32_t* v, const Env& e) const {
    if (p[0] == kFlat) {
      std::memcpy(L.mem.data() + p[1], v, T(type).words * 4);
    } else if (p[0] == kShared) {
      std::memcpy(e.shared + p[1], v, T(type).words * 4);
    } else {
      if (helper(e)) return;
      // Stores count 4 B per word that reached the buffer and report its address (any stage).
      Counters* c = buffer_counters(e);
      size_t size;
      WrittenWords written;
      uint8_t* b = space_bytes_rw(p[0], e, size, &written.base_address);
      if (c) written.sink = write_sink(e);
      store_buffer(type, b, size, p[1], p[2] >> 1, p[2] & 1, v, written);
      written.flush();
      if (c) c->buffer_bytes_written += 4 * written.words;
    }
  }

  // The counters a buffer load, store or atomic counts in: the fragment quad's, the compute chunk's, or
  // the vertex-stage chunk's (sim/vertex_stage.h).
  static Counters* buffer_counters(const Env& e) {
    return e.quad ? e.quad->counters : e.cc ? e.cc->counters : vertex_stage_counters();
  }
  // The sink a buffer read or write reports its address to: the quad's or chunk's sampling context's, or
  // the vertex-stage chunk's log (the vertex Env has no sampling context), or null when it does not ask.
  static TexelSink* read_sink(const Env& e) {
    if (e.quad || e.cc) return buffer_sink(e.sampling);
    TexelSink* s = vertex_stage_sink();
    return s && s->wants_buffer_reads ? s : nullptr;
  }
  static TexelSink* write_sink(const Env& e) {
    if (e.quad || e.cc) return buffer_write_sink(e.sampling);
    TexelSink* s = vertex_stage_sink();
    return s && s->wants_buffer_writes ? s : nullptr;
  }

  // The 32-bit word an atomic works on; `shared_by_threads` when other workgroups (other threads) may
  // reach it, so the read-modify-write must be a real atomic one: then it is a storage-buffer word, and
  // `address` is its virtual address.
  uint32_t* atomic_word(const uint32_t* p, const Env& e, bool& shared_by_threads, uint64_t& address) const {
    shared_by_threads = false;
    if (p[0] == kShared) return e.shared + p[1];
    if (p[0] == kFlat) M.fail("an atomic on invocation-private memory");
    size_t size;
    uint8_t* b = space_bytes_rw(p[0], e, size, &address);
    if (uint64_t(p[1]) + 4 > size) return nullptr;  // robust access: dropped, reads 0
    if ((reinterpret_cast<uintptr_t>(b) + p[1]) % 4) M.fail("an atomic on a buffer word that is not 4-byte aligned");
    shared_by_threads = true;
    address += p[1];
    return reinterpret_cast<uint32_t*>(b + p[1]);
  }

  // A storage-buffer atomic that reached its word: 4 B read (all but AtomicStore) and 4 B written (all but
  // AtomicLoad), in the fragment quad's or the compute chunk's counters, and the read's address to that
  // quad's or chunk's sink, as the other buffer-read sites do (docs/arch-models.md, "Buffers"). The
  // address is the word's own, so it does not depend on the order other threads' atomics ran in.
  void count_atomic(const Inst& in, const Env& e, uint64_t address) const {
    Counters* c = buffer_counters(e);
    if (!c) return;
    if (in.op != SpvOpAtomicStore) {
      c->buffer_bytes_read += 4;
      if (TexelSink* s = read_sink(e)) s->on_buffer_reads(&address, 1, 4);
    }
    if (in.op != SpvOpAtomicLoad) {
      // The write half of the read-modify-write: the same word, dirtying its line.
      c->buffer_bytes_written += 4;
      if (TexelSink* s = write_sink(e)) s->on_buffer_writes(&address, 1, 4);
    }
  }

  void atomic(Lane& L, const Inst& in, const Env& e) const {
    const uint32_t* o = M.ops(in);
    if (helper(e)) {  // no effect; the value a helper gets back is undefined: 0
      if (in.op != SpvOpAtomicStore) R(L, in.rid)[0] = 0;
      return;
    }
    // Shared memory (compute) is not buffer traffic; an out-of-range word (dropped) reaches no memory.
    bool mt;
    uint64_t address = 0;
    if (in.op == SpvOpAtomicStore) {
      uint32_t* w = atomic_word(R(L, o[0]), e, mt, address);
      const uint32_t v = R(L, o[3])[0];
      if (w && mt) count_atomic(in, e, address);
      if (w) mt ? std::atomic_ref<uint32_t>(*w).store(v) : void(*w = v);
      return;
    }
    uint32_t* w = atomic_word(R(L, o[2]), e, mt, address);
    uint32_t* r = R(L, in.rid);
    if (!w) {
      r[0] = 0;
      return;
    }
    if (mt) count_atomic(in, e, address);
    if (in.op == SpvOpAtomicLoad) {
      r[0] = mt ? std::atomic_ref<uint32_t>(*w).load() : *w;
      return;
    }
    const uint32_t v = in.op == SpvOpAtomicCompareExchange ? R(L, o[6])[0] : (in.op == SpvOpAtomicIIncrement || in.op == SpvOpAtomicIDecrement) ? 1u : R(L, o[5])[0];
    const uint32_t cmp = in.op == SpvOpAtomicCompareExchange ? R(L, o[7])[0] : 0;
    auto f = [&](uint32_t old) -> uint32_t {
      switch (in.op) {
        case SpvOpAtomicExchange: return v;
        case SpvOpAtomicCompareExchange: return old == cmp ? v : old;
        case SpvOpAtomicIIncrement: case SpvOpAtomicIAdd: return old + v;
        case SpvOpAtomicIDecrement: case SpvOpAtomicISub: return old - v;
        case SpvOpAtomicSMin: return uint32_t(std::min(i32(old), i32(v)));
        case SpvOpAtomicUMin: return std::min(old, v);
        case SpvOpAtomicSMax: return uint32_t(std::max(i32(old), i32(v)));
        case SpvOpAtomicUMax: return std::max(old, v);
        case SpvOpAtomicAnd: return old & v;
        case SpvOpAtomicOr: return old | v;
        default: return old ^ v;
      }
    };
    if (mt) {
      std::atomic_ref<uint32_t> a(*w);
      uint32_t old = a.load();
      while (!a.compare_exchange_weak(old, f(old))) {
      }
      r[0] = old;
    } else {
      r[0] = *w;
      *w = f(*w);
    }
  }

  Texture* storage_image(uint32_t slot, const Env& e) const {
    if (!e.cc || slot >= uint32_t(kMaxTextureBindings) || !e.cc->rw_textures[slot]) M.fail("storage image slot " + std::to_string(slot) + " is not bound");
    return e.cc->rw_textures[slot];
  }

  // Flattened offset and type of a composite's literal index path.
  uint32_t sub(uint32_t type, const uint32_t* lit, uint32_t n, uint32_t& off) const {
    for (uint32_t k = 0; k < n; ++k) {
      const Type& t = T(type);
      if (t.k == Type::Struct) off += t.member_word[lit[k]], type = t.members[lit[k]];
      else off += lit[k] * T(t.elem).words, type = t.elem;
    }
    return type;
  }

  const Texture& texture(uint32_t slot, const Env& e) const {
    if (slot >= uint32_t(kMaxTextureBindings) || !e.res->textures[slot]) M.fail("texture slot " + std::to_string(slot) + " is not bound");
    return *e.res->textures[slot];
  }
  const SamplerDesc& sampler(uint32_t slot, const Env& e) const {
    static const SamplerDesc kDefault;
    return e.res->samplers[slot] ? *e.res->samplers[slot] : kDefault;
  }

  glm::vec4 sample_explicit(uint32_t slot, const uint32_t* coord, uint32_t ctype, float lod, const Env& e) const {
    const Texture& t = texture(slot, e);
    const SamplerDesc& s = sampler(slot, e);
    SampleContext local;
    SampleContext& ctx = e.sampling ? *e.sampling : local;
    const uint32_t n = T(ctype).k == Type::Vector ? T(ctype).count : 1;
    const float c0 = f32(coord[0]), c1 = n > 1 ? f32(coord[1]) : 0.0f, c2 = n > 2 ? f32(coord[2]) : 0.0f;
    if (t.desc().cube) return sample_cube(t, s, glm::vec3(c0, c1, c2), lod, ctx);
    if (t.is_3d()) return sample_3d(t, s, glm::vec3(c0, c1, c2), lod, ctx);
    const uint32_t layer = n > 2 ? uint32_t(std::clamp(std::lround(c2), 0l, long(t.layers()) - 1)) : 0;
    return ::tessera::sample_lod(t, s, glm::vec2(c0, c1), lod, layer, ctx);
  }

  float glsl1(uint32_t e, float x) const {
    switch (e) {
      case GLSLstd450Round: return std::round(x);
      case GLSLstd450RoundEven: return std::nearbyint(x);
      case GLSLstd450Trunc: return std::trunc(x);
      case GLSLstd450FAbs: return std::fabs(x);
      case GLSLstd450FSign: return x > 0 ? 1.0f : x < 0 ? -1.0f : 0.0f;
      case GLSLstd450Floor: return std::floor(x);
      case GLSLstd450Ceil: return std::ceil(x);
      case GLSLstd450Fract: return x - std::floor(x);
      case GLSLstd450Radians: return x * 0.017453292519943295f;
      case GLSLstd450Degrees: return x * 57.29577951308232f;
      case GLSLstd450Sin: return std::sin(x);
      case GLSLstd450Cos: return std::cos(x);
      case GLSLstd450Tan: return std::tan(x);
      case GLSLstd450Asin: return std::asin(x);
      case GLSLstd450Acos: return std::acos(x);
      case GLSLstd450Atan: return std::atan(x);
      case GLSLstd450Sinh: return std::sinh(x);
      case GLSLstd450Cosh: return std::cosh(x);
      case GLSLstd450Tanh: return std::tanh(x);
      case GLSLstd450Exp: return std::exp(x);
      case GLSLstd450Log: return std::log(x);
      case GLSLstd450Exp2: return std::exp2(x);
      case GLSLstd450Log2: return std::log2(x);
      case GLSLstd450Sqrt: return std::sqrt(x);
      case GLSLstd450InverseSqrt: return 1.0f / std::sqrt(x);
      default: return 0.0f;
    }
  }

  void ext(Lane& L, const Inst& in) const {
    const uint32_t* o = M.ops(in);
    uint32_t* r = R(L, in.rid);
    const uint32_t e = o[3];
    const uint32_t n = std::max(1u, T(in.rtype).words);
    auto A = [&](uint32_t k) { return R(L, o[4 + k]); };
    switch (e) {
      case GLSLstd450SAbs: for (uint32_t i = 0; i < n; ++i) r[i] = uint32_t(std::abs(i32(A(0)[i]))); return;
      case GLSLstd450SSign: for (uint32_t i = 0; i < n; ++i) r[i] = uint32_t(i32(A(0)[i]) > 0 ? 1 : i32(A(0)[i]) < 0 ? -1 : 0); return;
      case GLSLstd450Atan2: for (uint32_t i = 0; i < n; ++i) r[i] = w32(std::atan2(f32(A(0)[i]), f32(A(1)[i]))); return;
      case GLSLstd450Pow: for (uint32_t i = 0; i < n; ++i) r[i] = w32(std::pow(f32(A(0)[i]), f32(A(1)[i]))); return;
      case GLSLstd450FMin: case GLSLstd450NMin: for (uint32_t i = 0; i < n; ++i) r[i] = w32(std::fmin(f32(A(0)[i]), f32(A(1)[i]))); return;
      case GLSLstd450FMax: case GLSLstd450NMax: for (uint32_t i = 0; i < n; ++i) r[i] = w32(std::fmax(f32(A(0)[i]), f32(A(1)[i]))); return;
      case GLSLstd450UMin: for (uint32_t i = 0; i < n; ++i) r[i] = std::min(A(0)[i], A(1)[i]); return;
      case GLSLstd450UMax: for (uint32_t i = 0; i < n; ++i) r[i] = std::max(A(0)[i], A(1)[i]); return;
      case GLSLstd450SMin: for (uint32_t i = 0; i < n; ++i) r[i] = uint32_t(std::min(i32(A(0)[i]), i32(A(1)[i]))); return;
      case GLSLstd450SMax: for (uint32_t i = 0; i < n; ++i) r[i] = uint32_t(std::max(i32(A(0)[i]), i32(A(1)[i]))); return;
      case GLSLstd450FClamp: case GLSLstd450NClamp:
        for (uint32_t i = 0; i < n; ++i) r[i] = w32(std::fmin(std::fmax(f32(A(0)[i]), f32(A(1)[i])), f32(A(2)[i])));
        return;
      case GLSLstd450UClamp: for (uint32_t i = 0; i < n; ++i) r[i] = std::min(std::max(A(0)[i], A(1)[i]), A(2)[i]); return;
      case GLSLstd450SClamp: for (uint32_t i = 0; i < n; ++i) r[i] = uint32_t(std::min(std::max(i32(A(0)[i]), i32(A(1)[i])), i32(A(2)[i]))); return;
      case GLSLstd450FMix:
        for (uint32_t i = 0; i < n; ++i) {
          const float x = f32(A(0)[i]), y = f32(A(1)[i]), a = f32(A(2)[i]);
          r[i] = w32(x * (1.0f - a) + y * a);
        }
        return;
      case GLSLstd450Step: for (uint32_t i = 0; i < n; ++i) r[i] = w32(f32(A(1)[i]) < f32(A(0)[i]) ? 0.0f : 1.0f); return;
      case GLSLstd450SmoothStep:
        for (uint32_t i = 0; i < n; ++i) {
          const float e0 = f32(A(0)[i]), e1 = f32(A(1)[i]), x = f32(A(2)[i]);
          const float t = std::clamp((x - e0) / (e1 - e0), 0.0f, 1.0f);
          r[i] = w32(t * t * (3.0f - 2.0f * t));
        }
        return;
      case GLSLstd450Fma: for (uint32_t i = 0; i < n; ++i) r[i] = w32(std::fma(f32(A(0)[i]), f32(A(1)[i]), f32(A(2)[i]))); return;
      case GLSLstd450Length: case GLSLstd450Distance: {
        const uint32_t an2 = T(type_of(o[4])).words;
        float s = 0;
        for (uint32_t i = 0; i < an2; ++i) {
          const float d = e == GLSLstd450Distance ? f32(A(0)[i]) - f32(A(1)[i]) : f32(A(0)[i]);
          s += d * d;
        }
        r[0] = w32(std::sqrt(s));
        return;
      }
      case GLSLstd450Cross: {
        const float a0 = f32(A(0)[0]), a1 = f32(A(0)[1]), a2 = f32(A(0)[2]), b0 = f32(A(1)[0]), b1 = f32(A(1)[1]), b2 = f32(A(1)[2]);
        r[0] = w32(a1 * b2 - b1 * a2), r[1] = w32(a2 * b0 - b2 * a0), r[2] = w32(a0 * b1 - b0 * a1);
        return;
      }
      case GLSLstd450Normalize: {
        float s = 0;
        for (uint32_t i = 0; i < n; ++i) s += f32(A(0)[i]) * f32(A(0)[i]);
        const float inv = 1.0f / std::sqrt(s);
        for (uint32_t i = 0; i < n; ++i) r[i] = w32(f32(A(0)[i]) * inv);
        return;
      }
      case GLSLstd450FaceForward: {
        float d = 0;
        for (uint32_t i = 0; i < n; ++i) d += f32(A(2)[i]) * f32(A(1)[i]);
        for (uint32_t i = 0; i < n; ++i) r[i] = w32(d < 0 ? f32(A(0)[i]) : -f32(A(0)[i]));
        return;
      }
      case GLSLstd450Reflect: {
        float d = 0;
        for (uint32_t i = 0; i < n; ++i) d += f32(A(1)[i]) * f32(A(0)[i]);
        for (uint32_t i = 0; i < n; ++i) r[i] = w32(f32(A(0)[i]) - 2.0f * d * f32(A(1)[i]));
        return;
      }
      default:
        for (uint32_t i = 0; i < n; ++i) r[i] = w32(glsl1(e, f32(A(0)[i])));
        return;
    }
  }

  // The type of a value id (from its defining instruction), for the few ops whose width is not the
  // result's. Looked up once per module in `value_type`.
  uint32_t type_of(uint32_t id) const { return value_type_[id]; }
  std::vector<uint32_t> value_type_;
  void index_types() {
    value_type_.assign(M.reg.size(), 0);
    for (const Inst& i : M.insts)
      if (i.rid && i.rtype) value_type_[i.rid] = i.rtype;
    // Constants and globals: from the module words.
    for (size_t p = 5; p < M.words.size();) {
      const uint32_t n = M.words[p] >> 16, op = M.words[p] & 0xFFFF;
      bool has_result = false, has_type = false;
      SpvHasResultAndType(SpvOp(op), &has_result, &has_type);
      if (has_result && has_type && M.words[p + 2] < value_type_.size()) value_type_[M.words[p + 2]] = M.words[p + 1];
      p += n;
    }
  }

  void branch(Lane& L, uint32_t label) const {
    L.prev = L.cur;
    L.cur = label;
    L.pc = M.label_at[label] + 1;
  }

  // Runs a lane until it finishes or reaches a quad instruction (left for the caller, pc on it).
  void run(Lane& L, const Env& e) const {
    while (!L.done) {
      const Inst& in = M.insts[L.pc];
      if (is_sync(in.op) && !L.at_sync) {
        L.at_sync = true;
        return;
      }
      L.at_sync = false;
      step(L, in, e);
    }
  }

  void step(Lane& L, const Inst& in, const Env& e) const {
    const uint32_t* o = M.ops(in);
    const uint32_t next = L.pc + 1;
    L.pc = next;
    uint32_t* r = in.rid && M.reg[in.rid] != kNone ? R(L, in.rid) : nullptr;
    const uint32_t n = in.rtype ? std::max(1u, T(in.rtype).words) : 0;
    auto A = [&](uint32_t k) { return R(L, o[2 + k]); };
#define FBIN(expr) for (uint32_t i = 0; i < n; ++i) { const float a = f32(A(0)[i]), b = f32(A(1)[i]); r[i] = w32(expr); } break;
#define IBIN(expr) for (uint32_t i = 0; i < n; ++i) { const uint32_t a = A(0)[i], b = A(1)[i]; (void)a; (void)b; r[i] = uint32_t(expr); } break;
#define FCMP(expr) for (uint32_t i = 0; i < n; ++i) { const float a = f32(A(0)[i]), b = f32(A(1)[i]); r[i] = (expr) ? 1u : 0u; } break;
    switch (in.op) {
      case SpvOpNop: case SpvOpLine: case SpvOpNoLine: case SpvOpSelectionMerge: case SpvOpLoopMerge: case SpvOpName:
      case SpvOpMemberName: case SpvOpFunction: case SpvOpFunctionParameter: case SpvOpUndef:
        break;
      case SpvOpLabel: L.prev = L.cur, L.cur = in.rid; break;  // fall-through into a label (not emitted by compilers)
      case SpvOpVariable:
        if (in.n > 3) std::memcpy(L.mem.data() + r[1], R(L, o[3]), T(T(in.rtype).elem).words * 4);
        break;
      case SpvOpLoad: load(L, A(0), in.rtype, r, e); break;
      case SpvOpStore: store(L, R(L, o[0]), M.types[type_of(o[1])].k == Type::Void ? 0 : type_of(o[1]), R(L, o[1]), e); break;
      case SpvOpCopyMemory: {
        const uint32_t t = T(type_of(o[1])).elem;
        std::vector<uint32_t> tmp(T(t).words);
        load(L, R(L, o[1]), t, tmp.data(), e);
        store(L, R(L, o[0]), t, tmp.data(), e);
        break;
      }
      case SpvOpAccessChain: case SpvOpInBoundsAccessChain:
        access_chain(L, A(0), T(type_of(o[2])).elem, o + 3, in.n - 3, r);
        break;
      case SpvOpCompositeConstruct: {
        uint32_t at = 0;
        for (uint32_t k = 2; k < in.n; ++k) {
          const uint32_t w = std::max(1u, T(type_of(o[k])).words);
          std::memcpy(r + at, R(L, o[k]), w * 4);
          at += w;
        }
        break;
      }
      case SpvOpCompositeExtract: {
        uint32_t off = 0;
        sub(type_of(o[2]), o + 3, in.n - 3, off);
        std::memcpy(r, A(0) + off, n * 4);
        break;
      }
      case SpvOpCompositeInsert: {
        const uint32_t w = T(in.rtype).words;
        std::vector<uint32_t> tmp(A(1), A(1) + w);
        uint32_t off = 0;
        const uint32_t st = sub(in.rtype, o + 4, in.n - 4, off);
        std::memcpy(tmp.data() + off, A(0), std::max(1u, T(st).words) * 4);
        std::memcpy(r, tmp.data(), w * 4);
        break;
      }
      case SpvOpVectorShuffle: {
        const uint32_t n1 = T(type_of(o[2])).words;
        uint32_t tmp[16];
        for (uint32_t i = 0; i < n; ++i) {
          const uint32_t c = o[4 + i];
          tmp[i] = c == 0xFFFFFFFFu ? 0 : c < n1 ? A(0)[c] : A(1)[c - n1];
        }
        std::memcpy(r, tmp, n * 4);
        break;
      }
      case SpvOpVectorExtractDynamic: r[0] = A(0)[std::min(A(1)[0], T(type_of(o[2])).words - 1)]; break;
      case SpvOpVectorInsertDynamic: {
        uint32_t tmp[16];
        std::memcpy(tmp, A(0), n * 4);
        tmp[std::min(A(2)[0], n - 1)] = A(1)[0];
        std::memcpy(r, tmp, n * 4);
        break;
      }
      case SpvOpCopyObject: std::memmove(r, A(0), n * 4); break;
      case SpvOpTranspose: {
        const Type& src = T(type_of(o[2]));
        const uint32_t cols = src.count, rows = T(src.elem).count;
        uint32_t tmp[16];
        for (uint32_t c = 0; c < cols; ++c)
          for (uint32_t rr = 0; rr < rows; ++rr) tmp[rr * cols + c] = A(0)[c * rows + rr];
        std::memcpy(r, tmp, n * 4);
        break;
      }
      case SpvOpFAdd: FBIN(a + b)
      case SpvOpFSub: FBIN(a - b)
      case SpvOpFMul: FBIN(a * b)
      case SpvOpFDiv: FBIN(a / b)
      case SpvOpFMod: FBIN(a - b * std::floor(a / b))
      case SpvOpFRem: FBIN(std::fmod(a, b))
      case SpvOpFNegate: for (uint32_t i = 0; i < n; ++i) r[i] = A(0)[i] ^ 0x80000000u; break;
      case SpvOpVectorTimesScalar: case SpvOpMatrixTimesScalar: {
        const float s = f32(A(1)[0]);
        for (uint32_t i = 0; i < n; ++i) r[i] = w32(f32(A(0)[i]) * s);
        break;
      }
      case SpvOpMatrixTimesVector: {
        const Type& m = T(type_of(o[2]));
        const uint32_t cols = m.count, rows = T(m.elem).count;
        float acc[4] = {0, 0, 0, 0};
        for (uint32_t c = 0; c < cols; ++c)
          for (uint32_t rr = 0; rr < rows; ++rr) acc[rr] += f32(A(0)[c * rows + rr]) * f32(A(1)[c]);
        for (uint32_t rr = 0; rr < rows; ++rr) r[rr] = w32(acc[rr]);
        break;
      }
      case SpvOpVectorTimesMatrix: {
        const Type& m = T(type_of(o[3]));
        const uint32_t cols = m.count, rows = T(m.elem).count;
        float acc[4] = {0, 0, 0, 0};
        for (uint32_t c = 0; c < cols; ++c)
          for (uint32_t rr = 0; rr < rows; ++rr) acc[c] += f32(A(0)[rr]) * f32(A(1)[c * rows + rr]);
        for (uint32_t c = 0; c < cols; ++c) r[c] = w32(acc[c]);
        break;
      }
      case SpvOpMatrixTimesMatrix: {
        const Type& a = T(type_of(o[2]));
        const Type& res = T(in.rtype);
        const uint32_t rows = T(a.elem).count, inner = a.count, cols = res.count;
        float tmp[16];
        for (uint32_t c = 0; c < cols; ++c)
          for (uint32_t rr = 0; rr < rows; ++rr) {
            float s = 0;
            for (uint32_t k = 0; k < inner; ++k) s += f32(A(0)[k * rows + rr]) * f32(A(1)[c * inner + k]);
            tmp[c * rows + rr] = s;
          }
        for (uint32_t i = 0; i < n; ++i) r[i] = w32(tmp[i]);
        break;
      }
      case SpvOpOuterProduct: {
        const uint32_t rows = T(type_of(o[2])).words, cols = T(type_of(o[3])).words;
        for (uint32_t c = 0; c < cols; ++c)
          for (uint32_t rr = 0; rr < rows; ++rr) r[c * rows + rr] = w32(f32(A(0)[rr]) * f32(A(1)[c]));
        break;
      }
      case SpvOpDot: {
        const uint32_t w = T(type_of(o[2])).words;
        float s = 0;
        for (uint32_t i = 0; i < w; ++i) s += f32(A(0)[i]) * f32(A(1)[i]);
        r[0] = w32(s);
        break;
      }
      case SpvOpIAdd: IBIN(a + b)
      case SpvOpISub: IBIN(a - b)
      case SpvOpIMul: IBIN(a * b)
      case SpvOpSDiv: IBIN(b ? i32(a) / i32(b) : 0)
      case SpvOpUDiv: IBIN(b ? a / b : 0)
      case SpvOpSRem: IBIN(b ? i32(a) % i32(b) : 0)
      case SpvOpSMod: IBIN(b ? ((i32(a) % i32(b)) + i32(b)) % i32(b) : 0)
      case SpvOpUMod: IBIN(b ? a % b : 0)
      case SpvOpShiftLeftLogical: IBIN(a << (b & 31))
      case SpvOpShiftRightLogical: IBIN(a >> (b & 31))
      case SpvOpShiftRightArithmetic: IBIN(i32(a) >> (b & 31))
      case SpvOpBitwiseAnd: IBIN(a & b)
      case SpvOpBitwiseOr: IBIN(a | b)
      case SpvOpBitwiseXor: IBIN(a ^ b)
      case SpvOpSNegate: for (uint32_t i = 0; i < n; ++i) r[i] = uint32_t(-i32(A(0)[i])); break;
      case SpvOpNot: for (uint32_t i = 0; i < n; ++i) r[i] = ~A(0)[i]; break;
      case SpvOpConvertFToS: for (uint32_t i = 0; i < n; ++i) r[i] = uint32_t(int32_t(f32(A(0)[i]))); break;
      case SpvOpConvertFToU: for (uint32_t i = 0; i < n; ++i) r[i] = uint32_t(std::max(0.0f, f32(A(0)[i]))); break;
      case SpvOpConvertSToF: for (uint32_t i = 0; i < n; ++i) r[i] = w32(float(i32(A(0)[i]))); break;
      case SpvOpConvertUToF: for (uint32_t i = 0; i < n; ++i) r[i] = w32(float(A(0)[i])); break;
      case SpvOpBitcast: std::memmove(r, A(0), n * 4); break;
      case SpvOpFOrdEqual: FCMP(a == b)
      case SpvOpFOrdNotEqual: FCMP(a != b && a == a && b == b)
      case SpvOpFOrdLessThan: FCMP(a < b)
      case SpvOpFOrdGreaterThan: FCMP(a > b)
      case SpvOpFOrdLessThanEqual: FCMP(a <= b)
      case SpvOpFOrdGreaterThanEqual: FCMP(a >= b)
      case SpvOpFUnordEqual: FCMP(!(a != b))
      case SpvOpFUnordNotEqual: FCMP(a != b)
      case SpvOpFUnordLessThan: FCMP(!(a >= b))
      case SpvOpFUnordGreaterThan: FCMP(!(a <= b))
      case SpvOpFUnordLessThanEqual: FCMP(!(a > b))
      case SpvOpFUnordGreaterThanEqual: FCMP(!(a < b))
      case SpvOpIEqual: case SpvOpLogicalEqual: IBIN(a == b)
      case SpvOpINotEqual: case SpvOpLogicalNotEqual: IBIN(a != b)
      case SpvOpSLessThan: IBIN(i32(a) < i32(b))
      case SpvOpSGreaterThan: IBIN(i32(a) > i32(b))
      case SpvOpSLessThanEqual: IBIN(i32(a) <= i32(b))
      case SpvOpSGreaterThanEqual: IBIN(i32(a) >= i32(b))
      case SpvOpULessThan: IBIN(a < b)
      case SpvOpUGreaterThan: IBIN(a > b)
      case SpvOpULessThanEqual: IBIN(a <= b)
      case SpvOpUGreaterThanEqual: IBIN(a >= b)
      case SpvOpLogicalAnd: IBIN(a && b)
      case SpvOpLogicalOr: IBIN(a || b)
      case SpvOpLogicalNot: for (uint32_t i = 0; i < n; ++i) r[i] = !A(0)[i]; break;
      case SpvOpSelect: {
        const bool scalar_cond = T(type_of(o[2])).words == 1;
        for (uint32_t i = 0; i < n; ++i) r[i] = (scalar_cond ? A(0)[0] : A(0)[i]) ? A(1)[i] : A(2)[i];
        break;
      }
      case SpvOpAny: {
        const uint32_t w = T(type_of(o[2])).words;
        uint32_t v = 0;
        for (uint32_t i = 0; i < w; ++i) v |= A(0)[i];
        r[0] = v != 0;
        break;
      }
      case SpvOpAll: {
        const uint32_t w = T(type_of(o[2])).words;
        uint32_t v = 1;
        for (uint32_t i = 0; i < w; ++i) v &= A(0)[i] != 0;
        r[0] = v;
        break;
      }
      case SpvOpIsNan: for (uint32_t i = 0; i < n; ++i) r[i] = std::isnan(f32(A(0)[i])); break;
      case SpvOpIsInf: for (uint32_t i = 0; i < n; ++i) r[i] = std::isinf(f32(A(0)[i])); break;
      case SpvOpExtInst:
        if (o[2] == M.glsl) ext(L, in);
        break;
      case SpvOpBranch: branch(L, o[0]); break;
      case SpvOpBranchConditional: branch(L, R(L, o[0])[0] ? o[1] : o[2]); break;
      case SpvOpSwitch: {
        const uint32_t sel = R(L, o[0])[0];
        uint32_t target = o[1];
        for (uint32_t k = 2; k + 1 < in.n; k += 2)
          if (o[k] == sel) target = o[k + 1];
        branch(L, target);
        break;
      }
      case SpvOpPhi: {
        bool found = false;
        for (uint32_t k = 2; k + 1 < in.n; k += 2)
          if (o[k + 1] == L.prev) {
            std::memmove(r, R(L, o[k]), n * 4);
            found = true;
            break;
          }
        if (!found) M.fail("phi without the predecessor taken");
        break;
      }
      case SpvOpFunctionCall: {
        const FunctionInfo& f = M.functions.at(o[2]);
        for (size_t k = 0; k < f.params.size(); ++k)
          std::memcpy(R(L, f.params[k]), R(L, o[3 + k]), std::max(1u, T(type_of(f.params[k])).words) * 4);
        L.stack.push_back({next, in.rid, L.cur, L.prev});
        L.pc = f.first + 1;
        L.prev = L.cur;
        L.cur = M.ops(M.insts[f.first])[0];
        break;
      }
      case SpvOpReturn: case SpvOpReturnValue: {
        if (L.stack.empty()) {
          L.done = true;
          break;
        }
        const Frame f = L.stack.back();
        L.stack.pop_back();
        if (in.op == SpvOpReturnValue) std::memmove(R(L, f.result), R(L, o[0]), std::max(1u, T(type_of(o[0])).words) * 4);
        L.pc = f.ret_pc;
        L.cur = f.cur;
        L.prev = f.prev;
        break;
      }
      case SpvOpKill: case SpvOpTerminateInvocation: case SpvOpDemoteToHelperInvocation:
        L.killed = L.done = true;
        break;
      case SpvOpUnreachable: L.done = true; break;
      case SpvOpSampledImage: case SpvOpImage: r[0] = A(0)[0]; break;
      case SpvOpImageSampleExplicitLod: {
        const uint32_t mask = in.n > 4 ? o[4] : 0;
        float lod = 0.0f;
        if (mask & SpvImageOperandsLodMask) lod = f32(R(L, o[5])[0]);
        else if (mask & SpvImageOperandsGradMask) {
          const Texture& t = texture(A(0)[0], e);
          const uint32_t* dx = R(L, o[5]);
          const uint32_t* dy = R(L, o[6]);
          lod = compute_lod(t, glm::vec2(f32(dx[0]), f32(dx[1])), glm::vec2(f32(dy[0]), f32(dy[1])));
        }
        if (mask & ~(SpvImageOperandsLodMask | SpvImageOperandsGradMask)) M.fail("image operands " + std::to_string(mask) + " are not supported");
        const glm::vec4 v = sample_explicit(A(0)[0], A(1), type_of(o[3]), lod, e);
        for (uint32_t i = 0; i < n; ++i) r[i] = w32(v[int(i)]);
        break;
      }
      case SpvOpImageSampleImplicitLod: {  // a lone lane (vertex stage, diverged quad): level 0
        const glm::vec4 v = sample_explicit(A(0)[0], A(1), type_of(o[3]), 0.0f, e);
        for (uint32_t i = 0; i < n; ++i) r[i] = w32(v[int(i)]);
        break;
      }
      case SpvOpImageFetch: {
        const Texture& t = texture(A(0)[0], e);
        const uint32_t mask = in.n > 4 ? o[4] : 0;
        const uint32_t lod = (mask & SpvImageOperandsLodMask) ? R(L, o[5])[0] : 0;
        const uint32_t* c = A(1);
        const uint32_t cn = T(type_of(o[3])).words;
        SampleContext local;
        const glm::vec4 v = fetch_texel(t, glm::ivec2(i32(c[0]), cn > 1 ? i32(c[1]) : 0), lod, cn > 2 ? c[2] : 0, 0, e.sampling ? *e.sampling : local);
        for (uint32_t i = 0; i < n; ++i) r[i] = w32(v[int(i)]);
        break;
      }
      case SpvOpImageRead: {
        const Type& it = T(type_of(o[2]));
        glm::vec4 v;
        if (it.dim == SpvDimSubpassData) {
          if (!e.quad || !e.quad->input_attachments) M.fail("a subpass input read outside a subpass with input attachments");
          v = e.quad->input(int(A(0)[0]), e.lane);
        } else {
          // imageLoad: a texel read through the sampling context (counted like a fetch); out of range reads 0.
          storage_image(A(0)[0], e);
          const uint32_t* c = A(1);
          const uint32_t cn = T(type_of(o[3])).words;
          v = e.cc->load(int(A(0)[0]), 0, cn > 2 ? c[2] : 0, c[0], cn > 1 ? c[1] : 0);
        }
        const bool as_int = T(in.rtype).k == Type::Vector ? T(T(in.rtype).elem).k == Type::Int : T(in.rtype).k == Type::Int;
        for (uint32_t i = 0; i < n; ++i) r[i] = as_int ? uint32_t(int32_t(v[int(i)])) : w32(v[int(i)]);
        break;
      }
      case SpvOpImageWrite: {  // imageStore: encoded through the image's format
        storage_image(R(L, o[0])[0], e);
        const uint32_t* c = R(L, o[1]);
        const uint32_t cn = T(type_of(o[1])).words;
        const uint32_t vt = type_of(o[2]);
        const uint32_t vn = T(vt).words;
        const bool as_int = T(vt).k == Type::Vector ? T(T(vt).elem).k == Type::Int : T(vt).k == Type::Int;
        const bool sign = as_int && (T(vt).k == Type::Vector ? T(T(vt).elem).sign : T(vt).sign);
        glm::vec4 v(0.0f, 0.0f, 0.0f, 1.0f);
        const uint32_t* x = R(L, o[2]);
        for (uint32_t i = 0; i < std::min(4u, vn); ++i) v[int(i)] = as_int ? (sign ? float(i32(x[i])) : float(x[i])) : f32(x[i]);
        e.cc->store(int(R(L, o[0])[0]), 0, cn > 2 ? c[2] : 0, c[0], cn > 1 ? c[1] : 0, v);
        break;
      }
      case SpvOpControlBarrier: case SpvOpMemoryBarrier: break;  // the workgroup met at the barrier (run_group)
      case SpvOpAtomicLoad: case SpvOpAtomicStore: case SpvOpAtomicExchange: case SpvOpAtomicCompareExchange:
      case SpvOpAtomicIIncrement: case SpvOpAtomicIDecrement: case SpvOpAtomicIAdd: case SpvOpAtomicISub:
      case SpvOpAtomicSMin: case SpvOpAtomicUMin: case SpvOpAtomicSMax: case SpvOpAtomicUMax:
      case SpvOpAtomicAnd: case SpvOpAtomicOr: case SpvOpAtomicXor:
        atomic(L, in, e);
        break;
      case SpvOpImageQuerySizeLod: case SpvOpImageQuerySize: {
        const Texture& t = T(type_of(o[2])).sampled == 2 ? *storage_image(A(0)[0], e) : texture(A(0)[0], e);
        const uint32_t lod = in.op == SpvOpImageQuerySizeLod ? A(1)[0] : 0;
        const uint32_t s[3] = {t.width(lod), t.height(lod), t.is_3d() ? t.depth(lod) : t.layers()};
        for (uint32_t i = 0; i < n; ++i) r[i] = s[i];
        break;
      }
      case SpvOpImageQueryLevels: r[0] = texture(A(0)[0], e).levels(); break;
      case SpvOpDPdx: case SpvOpDPdy: case SpvOpDPdxFine: case SpvOpDPdyFine: case SpvOpDPdxCoarse: case SpvOpDPdyCoarse:
        for (uint32_t i = 0; i < n; ++i) r[i] = 0;  // a lone lane: no neighbours
        break;
      case SpvOpFwidth: case SpvOpFwidthFine: case SpvOpFwidthCoarse:
        for (uint32_t i = 0; i < n; ++i) r[i] = 0;
        break;
      default: M.fail("instruction " + op_name(in.op) + " reached the interpreter unsupported");
    }
#undef FBIN
#undef IBIN
#undef FCMP
  }

  // A quad instruction for the lanes in `group` (all at the same instruction); absent lanes' operands
  // are the nearest present lane's.
  void quad_step(Lane* lanes, uint32_t group, const Inst& in, Env* envs) const {
    const uint32_t* o = M.ops(in);
    if (in.op == SpvOpControlBarrier) return;  // a fragment quad has no workgroup
    const uint32_t n = std::max(1u, T(in.rtype).words);
    auto src = [&](int l) {
      if (group >> l & 1) return l;
      for (int k : {l ^ 1, l ^ 2, l ^ 3})
        if (group >> k & 1) return k;
      return l;
    };
    if (in.op == SpvOpImageSampleImplicitLod) {
      const uint32_t mask = in.n > 4 ? o[4] : 0;
      if (mask & ~SpvImageOperandsBiasMask) M.fail("image operands " + std::to_string(mask) + " on an implicit-LOD sample are not supported");
      int l0 = 0;
      while (!(group >> l0 & 1)) ++l0;
      const uint32_t slot = R(lanes[l0], o[2])[0];
      const Texture& t = texture(slot, envs[l0]);
      const SamplerDesc& s = sampler(slot, envs[l0]);
      const uint32_t cn = T(type_of(o[3])).words;
      if (t.desc().cube || t.is_3d()) {
        for (int l = 0; l < 4; ++l)
          if (group >> l & 1) {
            const glm::vec4 v = sample_explicit(slot, R(lanes[l], o[3]), type_of(o[3]), 0.0f, envs[l]);
            for (uint32_t i = 0; i < n; ++i) R(lanes[l], in.rid)[i] = w32(v[int(i)]);
          }
        return;
      }
      glm::vec2 uv[4];
      for (int l = 0; l < 4; ++l) {
        const uint32_t* c = R(lanes[src(l)], o[3]);
        uv[l] = glm::vec2(f32(c[0]), f32(c[1]));
      }
      const uint32_t layer = cn > 2 ? uint32_t(std::clamp(std::lround(f32(R(lanes[l0], o[3])[2])), 0l, long(t.layers()) - 1)) : 0;
      glm::vec4 out[4];
      sample_quad(t, s, uv, out, layer, *envs[l0].sampling);
      for (int l = 0; l < 4; ++l)
        if (group >> l & 1)
          for (uint32_t i = 0; i < n; ++i) R(lanes[l], in.rid)[i] = w32(out[l][int(i)]);
      return;
    }
    const bool dx = in.op == SpvOpDPdx || in.op == SpvOpDPdxFine || in.op == SpvOpDPdxCoarse;
    const bool dy = in.op == SpvOpDPdy || in.op == SpvOpDPdyFine || in.op == SpvOpDPdyCoarse;
    float res[4][16];
    for (int l = 0; l < 4; ++l) {
      if (!(group >> l & 1)) continue;
      const uint32_t* v0x = R(lanes[src(l & ~1)], o[2]);
      const uint32_t* v1x = R(lanes[src(l | 1)], o[2]);
      const uint32_t* v0y = R(lanes[src(l & ~2)], o[2]);
      const uint32_t* v1y = R(lanes[src(l | 2)], o[2]);
      for (uint32_t i = 0; i < n; ++i) {
        const float ddx = f32(v1x[i]) - f32(v0x[i]), ddy = f32(v1y[i]) - f32(v0y[i]);
        res[l][i] = dx ? ddx : dy ? ddy : std::fabs(ddx) + std::fabs(ddy);
      }
    }
    for (int l = 0; l < 4; ++l)
      if (group >> l & 1)
        for (uint32_t i = 0; i < n; ++i) R(lanes[l], in.rid)[i] = w32(res[l][i]);
  }
};

// Per-thread interpreter state of a module: lanes reused across invocations (constants stay loaded).
struct ThreadState {
  const Module* module = nullptr;
  Lane lanes[4];
  std::vector<Lane> group;      // compute: one lane per invocation of the workgroup
  std::vector<uint32_t> shared;  // compute: the workgroup's shared memory
};
ThreadState& thread_state(const Module& m, uint32_t serial) {
  thread_local std::unordered_map<uint32_t, std::unique_ptr<ThreadState>> states;
  auto& s = states[serial];
  if (!s) s = std::make_unique<ThreadState>(), s->module = &m;
  return *s;
}
std::atomic<uint32_t> g_serial{0};

// Writes a Location variable's flattened words from/to Tessera's varying floats (4 per location).
template <class F> void for_locations(const Module& M, const Var& v, F&& f) {
  const Type& t = M.type(v.type);
  auto vec = [&](uint32_t type, uint32_t word, int loc) {
    const Type& x = M.type(type);
    f(word, x.words, loc * 4 + v.component);
  };
  if (t.k == Type::Matrix) {
    for (uint32_t c = 0; c < t.count; ++c) vec(t.elem, c * M.type(t.elem).words, v.location + int(c));
  } else if (t.k == Type::Array) {
    const Type& e = M.type(t.elem);
    const uint32_t per = e.k == Type::Matrix ? e.count : 1;
    for (uint32_t i = 0; i < t.count; ++i)
      for (uint32_t c = 0; c < per; ++c)
        vec(e.k == Type::Matrix ? e.elem : t.elem, i * e.words + c * (e.words / per), v.location + int(i * per + c));
  } else {
    vec(v.type, 0, v.location);
  }
}

class SpirvVS final : public VertexShader {
 public:
  explicit SpirvVS(std::unique_ptr<Module> m) : m_(std::move(m)), exec_(*m_), serial_(g_serial++) { exec_.index_types(); }
  const char* name() const override { return m_->name.c_str(); }
  int varying_count() const override { return (m_->max_location + 1) * 4; }
  ShaderCost cost() const override { return m_->cost; }
  void run(const ShaderResources& res, const VertexInput& in, VertexOutput& out) const override {
    const Module& M = *m_;
    ThreadState& ts = thread_state(M, serial_);
    Lane& L = ts.lanes[0];
    exec_.reset(L);
    for (const Var& v : M.vars) {
      if (v.storage != SpvStorageClassInput) continue;
      if (v.builtin == SpvBuiltInVertexIndex) L.mem[v.flat] = in.vertex_index;
      else if (v.builtin == SpvBuiltInInstanceIndex) {
        // Vulkan's InstanceIndex counts from the draw's first instance, which a header of 80 bytes carries.
        uint32_t first = 0;
        if (M.header_bytes >= 68 && res.uniform_bytes >= 68) std::memcpy(&first, res.uniforms + 64, 4);
        L.mem[v.flat] = in.instance_index + first;
      }
      else if (v.location >= 0 && v.location < kMaxVertexAttributes) {
        const Type& t = M.type(v.type);
        const uint32_t comp = t.k == Type::Vector ? t.elem : v.type;
        const bool is_int = M.type(comp).k == Type::Int;
        for (uint32_t i = 0; i < std::min(4u, t.words); ++i) {
          const float a = in.attr[v.location][int(i)];
          L.mem[v.flat + i] = is_int ? (M.type(comp).sign ? uint32_t(int32_t(a)) : uint32_t(a)) : w32(a);
        }
      }
    }
    Env e{&res, nullptr, nullptr, 0};
    while (!L.done) {
      exec_.run(L, e);
      if (L.at_sync) {
        exec_.step(L, M.insts[L.pc], e);
        L.at_sync = false;
      }
    }
    // Vulkan's viewport transform folded into Tessera's (full target, y up in NDC): the same window
    // position and depth, exactly when the viewport is the whole target.
    float clip[4];
    std::memcpy(clip, L.mem.data() + M.position, 16);
    float vp[8] = {0, 0, 1, 1, 0, 1, 1, 1};
    if (res.uniform_bytes >= 32) std::memcpy(vp, res.uniforms, 32);
    const float W = vp[6], H = vp[7];
    const float x = clip[0], y = clip[1], z = clip[2], w = clip[3];
    if (W > 0 && H > 0 && !(vp[0] == 0 && vp[1] == 0 && vp[2] == W && vp[3] == H)) {
      out.clip.x = x * (vp[2] / W) + w * ((2 * vp[0] + vp[2]) / W - 1);
      out.clip.y = -(y * (vp[3] / H) + w * ((2 * vp[1] + vp[3]) / H - 1));
    } else {
      out.clip.x = x;
      out.clip.y = -y;
    }
    out.clip.z = (vp[4] == 0 && vp[5] == 1) ? z : vp[4] * w + z * (vp[5] - vp[4]);
    out.clip.w = w;
    for (float& f : out.varyings) f = 0.0f;
    for (const Var& v : M.vars)
      if (v.storage == SpvStorageClassOutput && v.location >= 0)
        for_locations(M, v, [&](uint32_t word, uint32_t n, int at) {
          for (uint32_t i = 0; i < n && at + int(i) < kMaxVaryings; ++i) out.varyings[at + int(i)] = f32(L.mem[v.flat + word + i]);
        });
  }

 private:
  std::unique_ptr<Module> m_;
  Exec exec_;
  uint32_t serial_;
};

class SpirvFS final : public FragmentShader {
 public:
  explicit SpirvFS(std::unique_ptr<Module> m) : m_(std::move(m)), exec_(*m_), serial_(g_serial++) { exec_.index_types(); }
  const char* name() const override { return m_->name.c_str(); }
  ShaderCost cost() const override { return m_->cost; }
  // Vulkan runs the depth and stencil tests after a fragment shader that writes buffers unless it asks
  // for EarlyFragmentTests: so do Tessera's late tests.
  bool may_discard() const override { return m_->discards || (m_->buffer_writes && !m_->early_fragment_tests); }
  bool writes_depth() const override { return m_->frag_depth != kNone; }
  void run(FragmentQuad& q) const override {
    const Module& M = *m_;
    ThreadState& ts = thread_state(M, serial_);
    Lane* lanes = ts.lanes;
    Env envs[4];
    for (int l = 0; l < 4; ++l) {
      Lane& L = lanes[l];
      exec_.reset(L);
      envs[l] = Env{q.res, q.sampling, &q, l};
      for (const Var& v : M.vars) {
        if (v.storage != SpvStorageClassInput) continue;
        if (v.builtin == SpvBuiltInFragCoord) {
          const float fc[4] = {float(q.x + (l & 1)) + 0.5f, float(q.y + (l >> 1)) + 0.5f, q.frag_z[l], 1.0f};
          std::memcpy(L.mem.data() + v.flat, fc, 16);
        } else if (v.builtin == SpvBuiltInFrontFacing) {
          L.mem[v.flat] = q.front_facing;
        } else if (v.builtin == SpvBuiltInHelperInvocation) {
          L.mem[v.flat] = !(q.live >> l & 1);
        } else if (v.location >= 0) {
          for_locations(M, v, [&](uint32_t word, uint32_t n, int at) {
            for (uint32_t i = 0; i < n && at + int(i) < kMaxVaryings; ++i) L.mem[v.flat + word + i] = w32(q.varyings[at + int(i)][l]);
          });
        }
      }
    }
    for (;;) {
      uint32_t waiting = 0;
      for (int l = 0; l < 4; ++l) {
        exec_.run(lanes[l], envs[l]);
        if (!lanes[l].done) waiting |= 1u << l;
      }
      if (!waiting) break;
      int l0 = 0;
      while (!(waiting >> l0 & 1)) ++l0;
      uint32_t group = 0;
      for (int l = 0; l < 4; ++l)
        if ((waiting >> l & 1) && lanes[l].pc == lanes[l0].pc) group |= 1u << l;
      const Inst& in = M.insts[lanes[l0].pc];
      exec_.quad_step(lanes, group, in, envs);
      for (int l = 0; l < 4; ++l)
        if (group >> l & 1) lanes[l].pc++, lanes[l].at_sync = false;
    }
    for (int l = 0; l < 4; ++l) {
      Lane& L = lanes[l];
      if (L.killed) q.discarded |= 1u << l;
      for (const Var& v : M.vars) {
        if (v.storage != SpvStorageClassOutput || v.location < 0 || v.location >= kMaxColorTargets) continue;
        const uint32_t n = std::min(4u, M.type(v.type).words);
        glm::vec4 c(0.0f, 0.0f, 0.0f, 1.0f);
        for (uint32_t i = 0; i < n; ++i) c[int(i)] = f32(L.mem[v.flat + i]);
        q.color[v.location][l] = c;
      }
      if (M.frag_depth != kNone) q.depth_out[l] = f32(L.mem[M.frag_depth]);
    }
  }

 private:
  std::unique_ptr<Module> m_;
  Exec exec_;
  uint32_t serial_;
};

// A compute shader: a workgroup's invocations run one after another on their own program counters,
// each until it finishes or reaches OpControlBarrier; when every unfinished invocation waits there,
// they all go on (a barrier is the boundary between two loops over the group, as sim/pipeline.h says).
class SpirvCS final : public ComputeShader {
 public:
  explicit SpirvCS(std::unique_ptr<Module> m) : m_(std::move(m)), exec_(*m_), serial_(g_serial++) { exec_.index_types(); }
  const char* name() const override { return m_->name.c_str(); }
  glm::uvec3 local_size() const override { return {m_->local_size[0], m_->local_size[1], m_->local_size[2]}; }
  ShaderCost cost() const override { return m_->cost; }
  void run_group(ComputeContext& ctx) const override {
    const Module& M = *m_;
    ThreadState& ts = thread_state(M, serial_);
    const uint32_t lx = M.local_size[0], ly = M.local_size[1], lz = M.local_size[2], n = lx * ly * lz;
    if (ts.group.size() != n) ts.group.resize(n);
    ts.shared.assign(M.shared_words, 0);  // Vulkan leaves it undefined; zero keeps replays deterministic
    Env e{ctx.res, ctx.sampling, nullptr, 0, &ctx, ts.shared.data()};
    for (uint32_t i = 0; i < n; ++i) {
      Lane& L = ts.group[i];
      exec_.reset(L);
      const uint32_t local[3] = {i % lx, (i / lx) % ly, i / (lx * ly)};
      for (const Var& v : M.vars) {
        if (v.storage != SpvStorageClassInput) continue;
        uint32_t* d = L.mem.data() + v.flat;
        switch (v.builtin) {
          case SpvBuiltInLocalInvocationId: for (int k = 0; k < 3; ++k) d[k] = local[k]; break;
          case SpvBuiltInGlobalInvocationId:
            for (int k = 0; k < 3; ++k) d[k] = ctx.group_id[k] * M.local_size[k] + local[k];
            break;
          case SpvBuiltInWorkgroupId: for (int k = 0; k < 3; ++k) d[k] = ctx.group_id[k]; break;
          case SpvBuiltInNumWorkgroups: for (int k = 0; k < 3; ++k) d[k] = ctx.group_count[k]; break;
          case SpvBuiltInLocalInvocationIndex: d[0] = i; break;
          default: break;
        }
      }
    }
    (void)lz;
    for (;;) {
      bool waiting = false;
      for (uint32_t i = 0; i < n; ++i) {
        Lane& L = ts.group[i];
        // Derivatives and implicit-LOD samples have no quad here: they run as a lone lane's.
        while (!L.done) {
          exec_.run(L, e);
          if (L.done || M.insts[L.pc].op == SpvOpControlBarrier) break;
        }
        waiting |= !L.done;
      }
      if (!waiting) break;  // else every unfinished invocation is at a barrier, and runs on past it
    }
  }

 private:
  std::unique_ptr<Module> m_;
  Exec exec_;
  uint32_t serial_;
};

}  // namespace

std::unique_ptr<ComputeShader> make_compute_shader(const std::string& name, const std::string& entry, const std::string& interface,
                                                   const std::vector<uint8_t>& spirv) {
  return std::make_unique<SpirvCS>(std::make_unique<Module>(name, Stage::Compute, entry, interface, spirv));
}

std::unique_ptr<VertexShader> make_vertex_shader(const std::string& name, const std::string& entry, const std::string& interface,
                                                 const std::vector<uint8_t>& spirv) {
  return std::make_unique<SpirvVS>(std::make_unique<Module>(name, Stage::Vertex, entry, interface, spirv));
}
std::unique_ptr<FragmentShader> make_fragment_shader(const std::string& name, const std::string& entry, const std::string& interface,
                                                     const std::vector<uint8_t>& spirv) {
  return std::make_unique<SpirvFS>(std::make_unique<Module>(name, Stage::Fragment, entry, interface, spirv));
}

void register_module(const std::string& name, Stage stage, const std::string& entry, const std::string& interface,
                     const std::vector<uint8_t>& spirv) {
  // Registered shaders live for the process (the registry holds plain pointers).
  if (stage == Stage::Vertex) register_shader(make_vertex_shader(name, entry, interface, spirv).release());
  else if (stage == Stage::Fragment) register_shader(make_fragment_shader(name, entry, interface, spirv).release());
  else register_shader(make_compute_shader(name, entry, interface, spirv).release());
}

}  // namespace tessera::spirv
