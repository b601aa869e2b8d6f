// torch.save zip files: libzip for the archive, a data-only interpreter of the state-dict pickle
// subset (include/dinemo/backbone/checkpoint.hpp, docs/formats.md).
#include <zip.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cstring>
#include <fstream>
#include <limits>
#include <memory>
#include <optional>
#include <unordered_map>

#include "checkpoint_internal.hpp"
#include "dinemo/backbone/checkpoint.hpp"
#include "dinemo/core/error.hpp"

namespace dinemo::backbone {
namespace {

using detail::StoredType;

// ------------------------------------------------------------------------------------------------
// The pickle subset.
// ------------------------------------------------------------------------------------------------

enum class Kind : std::uint8_t { kNone, kBool, kInt, kFloat, kString, kTuple, kList, kDict, kGlobal, kStorage, kTensor };
enum class Callable : std::uint8_t { kOrderedDict, kRebuildTensorV2, kRebuildParameter, kStorageType };

const char* KindName(Kind k) {
  static const char* kNames[] = {"None", "bool", "int", "float", "str", "tuple", "list", "dict", "global", "storage",
                                 "tensor"};
  return kNames[static_cast<int>(k)];
}

/// One pickle object. Objects live in the interpreter's arena and refer to each other by index,
/// so a malicious cycle or a deep nesting never recurses in a destructor.
struct Obj {
  Kind kind = Kind::kNone;
  std::int64_t i = 0;                 // int, bool; storage: numel; tensor: storage offset
  std::string s;                      // str; storage: key
  std::vector<std::uint32_t> items;   // tuple, list; dict: key, value, key, value, ...
  Callable callable = Callable::kOrderedDict;
  StoredType type = StoredType::kF32; // storage type (global) / storage
  std::uint32_t storage = 0;          // tensor: its storage object
  std::vector<std::int64_t> shape, stride;  // tensor
};

struct StorageGlobal {
  const char* name;
  StoredType type;
};
constexpr StorageGlobal kStorageGlobals[] = {
    {"FloatStorage", StoredType::kF32},  {"HalfStorage", StoredType::kF16},  {"BFloat16Storage", StoredType::kBF16},
    {"DoubleStorage", StoredType::kF64}, {"LongStorage", StoredType::kI64},  {"IntStorage", StoredType::kI32},
    {"ShortStorage", StoredType::kI16},  {"CharStorage", StoredType::kI8},   {"ByteStorage", StoredType::kU8},
    {"BoolStorage", StoredType::kBool}};

const char* OpcodeName(std::uint8_t op) {
  switch (op) {
    case 'i': return "INST";
    case 'o': return "OBJ";
    case 0x81: return "NEWOBJ";
    case 0x92: return "NEWOBJ_EX";
    case 'P': return "PERSID";
    case 0x82: case 0x83: case 0x84: return "EXT";
    case 'I': return "INT";
    case 'L': return "LONG";
    case 'S': return "STRING";
    case 'V': return "UNICODE";
    case 'F': return "FLOAT";
    case 'p': return "PUT";
    case 'g': return "GET";
    case 'l': return "LIST";
    case 'd': return "DICT";
    case '0': return "POP";
    case '1': return "POP_MARK";
    case '2': return "DUP";
    case 'T': return "BINSTRING";
    case 'U': return "SHORT_BINSTRING";
    case 'B': return "BINBYTES";
    case 'C': return "SHORT_BINBYTES";
    case 0x8b: return "LONG4";
    case 0x8d: return "BINUNICODE8";
    case 0x8e: return "BINBYTES8";
    case 0x8f: return "EMPTY_SET";
    case 0x90: return "ADDITEMS";
    case 0x91: return "FROZENSET";
    case 0x96: return "BYTEARRAY8";
    case 0x97: return "NEXT_BUFFER";
    case 0x98: return "READONLY_BUFFER";
    default: return "unknown";
  }
}

class Unpickler {
 public:
  Unpickler(std::span<const std::uint8_t> code, std::string where, const CheckpointLimits& limits)
      : code_(code), where_(std::move(where)), limits_(limits) {}

  /// Runs the pickle to STOP; returns the one object left on the stack.
  std::uint32_t Run() {
    for (;;) {
      const std::size_t at = pos_;
      const std::uint8_t op = U8();
      switch (op) {
        case 0x80: {  // PROTO
          const int proto = U8();
          DINEMO_CHECK(proto >= 2 && proto <= 5, where_, ": pickle protocol ", proto, " (2 to 5 are read)");
          break;
        }
        case 0x95: Bytes(8); break;  // FRAME: a hint only
        case '.': {                  // STOP
          DINEMO_CHECK(stack_.size() == 1 && marks_.empty(), where_, ": STOP with ", stack_.size(),
                       " objects on the stack (a state dict pickle leaves one)");
          return stack_.back();
        }
        case '(':  // MARK
          DINEMO_CHECK(marks_.size() < limits_.max_stack, where_, ": more than ", limits_.max_stack, " MARKs");
          marks_.push_back(stack_.size());
          break;
        case 'N': Push(New(Kind::kNone)); break;
        case 0x88: case 0x89: {  // NEWTRUE, NEWFALSE
          const auto o = New(Kind::kBool);
          objs_[o].i = op == 0x88;
          Push(o);
          break;
        }
        case 'K': PushInt(U8()); break;                                  // BININT1
        case 'M': PushInt(U16()); break;                                 // BININT2
        case 'J': PushInt(static_cast<std::int32_t>(U32())); break;      // BININT
        case 0x8a: {                                                     // LONG1
          const int n = U8();
          DINEMO_CHECK(n <= 8, where_, ": LONG1 of ", n, " bytes at byte ", at, " (at most 8 are read)");
          const auto b = Bytes(static_cast<std::size_t>(n));
          std::uint64_t v = 0;
          for (int k = 0; k < n; ++k) v |= std::uint64_t{b[static_cast<std::size_t>(k)]} << (8 * k);
          if (n > 0 && n < 8 && (b[static_cast<std::size_t>(n - 1)] & 0x80)) v |= ~std::uint64_t{0} << (8 * n);
          PushInt(static_cast<std::int64_t>(v));
          break;
        }
        case 'G': {  // BINFLOAT (big-endian)
          Bytes(8);  // no float is part of a tensor's description: the value is not kept
          Push(New(Kind::kFloat));
          break;
        }
        case 'X': PushString(U32()); break;   // BINUNICODE
        case 0x8c: PushString(U8()); break;   // SHORT_BINUNICODE
        case ')': Push(New(Kind::kTuple)); break;
        case 't': PushContainer(Kind::kTuple, PopMark()); break;
        case 0x85: case 0x86: case 0x87: {  // TUPLE1..3
          const std::size_t n = op - 0x84u;
          Need(n, "TUPLE");
          std::vector<std::uint32_t> items(stack_.end() - static_cast<std::ptrdiff_t>(n), stack_.end());
          stack_.resize(stack_.size() - n);
          PushContainer(Kind::kTuple, std::move(items));
          break;
        }
        case ']': Push(New(Kind::kList)); break;
        case '}': Push(New(Kind::kDict)); break;
        case 'a': {  // APPEND
          Need(2, "APPEND");
          const auto v = Pop();
          Expect(Top(), Kind::kList, "APPEND").items.push_back(v);
          break;
        }
        case 'e': {  // APPENDS
          auto items = PopMark();
          Need(1, "APPENDS");
          auto& list = Expect(Top(), Kind::kList, "APPENDS").items;
          list.insert(list.end(), items.begin(), items.end());
          break;
        }
        case 's': {  // SETITEM
          Need(3, "SETITEM");
          const auto v = Pop();
          const auto k = Pop();
          auto& dict = Expect(Top(), Kind::kDict, "SETITEM").items;
          dict.push_back(k);
          dict.push_back(v);
          break;
        }
        case 'u': {  // SETITEMS
          auto items = PopMark();
          DINEMO_CHECK(items.size() % 2 == 0, where_, ": SETITEMS of an odd number of objects at byte ", at);
          Need(1, "SETITEMS");
          auto& dict = Expect(Top(), Kind::kDict, "SETITEMS").items;
          dict.insert(dict.end(), items.begin(), items.end());
          break;
        }
        case 'q': Put(U8()); break;          // BINPUT
        case 'r': Put(U32()); break;         // LONG_BINPUT
        case 0x94: Put(memo_.size()); break; // MEMOIZE
        case 'h': Push(Get(U8())); break;    // BINGET
        case 'j': Push(Get(U32())); break;   // LONG_BINGET
        case 'c': {                          // GLOBAL
          std::string module = Line();
          std::string name = Line();
          Push(Global(module, name));
          break;
        }
        case 0x93: {  // STACK_GLOBAL
          Need(2, "STACK_GLOBAL");
          const auto name = Pop();
          const auto module = Pop();
          DINEMO_CHECK(objs_[name].kind == Kind::kString && objs_[module].kind == Kind::kString, where_,
                       ": STACK_GLOBAL of non-strings at byte ", at);
          Push(Global(objs_[module].s, objs_[name].s));
          break;
        }
        case 'Q': Push(PersistentLoad(Pop1("BINPERSID"))); break;
        case 'R': {  // REDUCE
          Need(2, "REDUCE");
          const auto args = Pop();
          const auto fn = Pop();
          Push(Reduce(fn, args, at));
          break;
        }
        case 'b': {  // BUILD: only the OrderedDict's attribute dict (torch's _metadata), ignored
          Need(2, "BUILD");
          Pop();
          DINEMO_CHECK(objs_[Top()].kind == Kind::kDict, where_, ": BUILD on a ", KindName(objs_[Top()].kind),
                       " at byte ", at, " (only an OrderedDict's attributes are accepted)");
          break;
        }
        default:
          Fail(where_, ": pickle opcode 0x", Hex(op), " (", OpcodeName(op), ") at byte ", at,
               " is not part of the state-dict subset that is read (docs/formats.md)");
      }
    }
  }

  const Obj& obj(std::uint32_t i) const { return objs_[i]; }

 private:
  static std::string Hex(std::uint8_t b) {
    static const char* d = "0123456789abcdef";
    return {d[b >> 4], d[b & 15]};
  }
  std::span<const std::uint8_t> Bytes(std::size_t n) {
    DINEMO_CHECK(n <= code_.size() - pos_, where_, ": truncated (", n, " bytes needed at byte ", pos_, " of ",
                 code_.size(), ")");
    const auto s = code_.subspan(pos_, n);
    pos_ += n;
    return s;
  }
  std::uint8_t U8() { return Bytes(1)[0]; }
  std::uint32_t U16() {
    const auto b = Bytes(2);
    return b[0] | (std::uint32_t{b[1]} << 8);
  }
  std::uint32_t U32() {
    const auto b = Bytes(4);
    return b[0] | (std::uint32_t{b[1]} << 8) | (std::uint32_t{b[2]} << 16) | (std::uint32_t{b[3]} << 24);
  }
  std::string Line() {
    std::string s;
    for (;;) {
      const char c = static_cast<char>(U8());
      if (c == '\n') return s;
      DINEMO_CHECK(s.size() < 256, where_, ": GLOBAL name longer than 256 characters at byte ", pos_);
      s += c;
    }
  }

  std::uint32_t New(Kind kind) {
    DINEMO_CHECK(objs_.size() < limits_.max_stack * 4, where_, ": more than ", limits_.max_stack * 4,
                 " pickle objects");
    objs_.emplace_back().kind = kind;
    return static_cast<std::uint32_t>(objs_.size() - 1);
  }
  void Push(std::uint32_t o) {
    DINEMO_CHECK(stack_.size() < limits_.max_stack, where_, ": pickle stack deeper than ", limits_.max_stack);
    stack_.push_back(o);
  }
  void PushInt(std::int64_t v) {
    const auto o = New(Kind::kInt);
    objs_[o].i = v;
    Push(o);
  }
  void PushString(std::uint32_t n) {
    const auto b = Bytes(n);
    const auto o = New(Kind::kString);
    objs_[o].s.assign(b.begin(), b.end());
    Push(o);
  }
  void PushContainer(Kind kind, std::vector<std::uint32_t> items) {
    const auto o = New(kind);
    objs_[o].items = std::move(items);
    Push(o);
  }
  /// Objects above the last stack frame the mark made (at least `n` of them must be there).
  void Need(std::size_t n, const char* op) {
    const std::size_t floor = marks_.empty() ? 0 : marks_.back();
    DINEMO_CHECK(stack_.size() >= floor + n, where_, ": ", op, " on a stack of ", stack_.size() - floor,
                 " objects at byte ", pos_ - 1);
  }
  std::uint32_t Pop() {
    const auto o = stack_.back();
    stack_.pop_back();
    return o;
  }
  std::uint32_t Pop1(const char* op) {
    Need(1, op);
    return Pop();
  }
  std::uint32_t Top() const { return stack_.back(); }
  std::vector<std::uint32_t> PopMark() {
    DINEMO_CHECK(!marks_.empty(), where_, ": no MARK before byte ", pos_ - 1);
    const std::size_t m = marks_.back();
    marks_.pop_back();
    std::vector<std::uint32_t> items(stack_.begin() + static_cast<std::ptrdiff_t>(m), stack_.end());
    stack_.resize(m);
    return items;
  }
  Obj& Expect(std::uint32_t o, Kind kind, const char* op) {
    DINEMO_CHECK(objs_[o].kind == kind, where_, ": ", op, " on a ", KindName(objs_[o].kind), " at byte ", pos_ - 1);
    return objs_[o];
  }
  void Put(std::size_t key) {
    DINEMO_CHECK(!stack_.empty(), where_, ": memo PUT on an empty stack at byte ", pos_ - 1);
    DINEMO_CHECK(memo_.size() < limits_.max_memo || memo_.count(key), where_, ": more than ", limits_.max_memo,
                 " memo entries");
    memo_[key] = stack_.back();
  }
  std::uint32_t Get(std::size_t key) const {
    const auto it = memo_.find(key);
    DINEMO_CHECK(it != memo_.end(), where_, ": memo GET of the unset key ", key, " at byte ", pos_ - 1);
    return it->second;
  }

  std::uint32_t Global(const std::string& module, const std::string& name) {
    std::optional<Callable> c;
    StoredType type = StoredType::kF32;
    if (module == "collections" && name == "OrderedDict") c = Callable::kOrderedDict;
    if (module == "torch._utils" && name == "_rebuild_tensor_v2") c = Callable::kRebuildTensorV2;
    if (module == "torch._utils" && name == "_rebuild_parameter") c = Callable::kRebuildParameter;
    if (module == "torch") {
      for (const auto& g : kStorageGlobals)
        if (name == g.name) {
          c = Callable::kStorageType;
          type = g.type;
        }
    }
    DINEMO_CHECK(c.has_value(), where_, ": pickle global '", module, " ", name,
                 "' is refused (a state dict needs only collections.OrderedDict, "
                 "torch._utils._rebuild_tensor_v2 / _rebuild_parameter and torch.*Storage; docs/formats.md)");
    const auto o = New(Kind::kGlobal);
    objs_[o].callable = *c;
    objs_[o].type = type;
    return o;
  }

  /// ('storage', torch.<T>Storage, key, location, numel) → a storage reference.
  std::uint32_t PersistentLoad(std::uint32_t pid) {
    const Obj& t = objs_[pid];
    DINEMO_CHECK(t.kind == Kind::kTuple && t.items.size() == 5 && objs_[t.items[0]].kind == Kind::kString &&
                     objs_[t.items[0]].s == "storage" && objs_[t.items[1]].kind == Kind::kGlobal &&
                     objs_[t.items[1]].callable == Callable::kStorageType &&
                     objs_[t.items[2]].kind == Kind::kString && objs_[t.items[3]].kind == Kind::kString &&
                     objs_[t.items[4]].kind == Kind::kInt,
                 where_, ": BINPERSID of something other than ('storage', torch.<T>Storage, key, location, numel) at byte ",
                 pos_ - 1);
    const StoredType type = objs_[t.items[1]].type;
    const std::string key = objs_[t.items[2]].s;
    const std::int64_t numel = objs_[t.items[4]].i;
    DINEMO_CHECK(!key.empty() && key.size() <= 64 && key.find_first_not_of(
        "0123456789abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ_") == std::string::npos,
                 where_, ": storage key '", key, "' is not a plain name");
    DINEMO_CHECK(numel >= 0 && static_cast<std::uint64_t>(numel) <=
                                   limits_.max_tensor_bytes / static_cast<std::size_t>(detail::Info(type).bytes),
                 where_, ": storage ", key, " of ", numel, " elements (the limit is ", limits_.max_tensor_bytes,
                 " bytes)");
    const auto o = New(Kind::kStorage);
    objs_[o].type = type;
    objs_[o].s = key;
    objs_[o].i = numel;
    return o;
  }

  std::vector<std::int64_t> IntTuple(std::uint32_t o, const char* what, std::size_t at) const {
    const Obj& t = objs_[o];
    DINEMO_CHECK(t.kind == Kind::kTuple, where_, ": _rebuild_tensor_v2 ", what, " is a ", KindName(t.kind),
                 ", not a tuple (byte ", at, ")");
    DINEMO_CHECK(static_cast<int>(t.items.size()) <= limits_.max_rank, where_, ": tensor of rank ", t.items.size(),
                 " (the limit is ", limits_.max_rank, ")");
    std::vector<std::int64_t> v;
    for (const auto i : t.items) {
      DINEMO_CHECK(objs_[i].kind == Kind::kInt, where_, ": _rebuild_tensor_v2 ", what, " holds a ",
                   KindName(objs_[i].kind), " (byte ", at, ")");
      v.push_back(objs_[i].i);
    }
    return v;
  }

  std::uint32_t Reduce(std::uint32_t fn, std::uint32_t args, std::size_t at) {
    DINEMO_CHECK(objs_[fn].kind == Kind::kGlobal && objs_[args].kind == Kind::kTuple, where_,
                 ": REDUCE of a ", KindName(objs_[fn].kind), " with ", KindName(objs_[args].kind), " arguments at byte ",
                 at);
    const std::vector<std::uint32_t> a = objs_[args].items;
    switch (objs_[fn].callable) {
      case Callable::kOrderedDict:
        DINEMO_CHECK(a.empty(), where_, ": OrderedDict called with arguments at byte ", at);
        return New(Kind::kDict);
      case Callable::kRebuildTensorV2: {
        // (storage, storage_offset, size, stride, requires_grad, backward_hooks[, metadata])
        DINEMO_CHECK((a.size() == 6 || a.size() == 7) && objs_[a[0]].kind == Kind::kStorage &&
                         objs_[a[1]].kind == Kind::kInt,
                     where_, ": _rebuild_tensor_v2 called with other than (storage, offset, size, stride, ...) at byte ", at);
        auto shape = IntTuple(a[2], "size", at);
        auto stride = IntTuple(a[3], "stride", at);
        DINEMO_CHECK(shape.size() == stride.size(), where_, ": tensor with ", shape.size(), " sizes and ", stride.size(),
                     " strides at byte ", at);
        const auto o = New(Kind::kTensor);
        objs_[o].storage = a[0];
        objs_[o].i = objs_[a[1]].i;
        objs_[o].shape = std::move(shape);
        objs_[o].stride = std::move(stride);
        return o;
      }
      case Callable::kRebuildParameter:  // (data, requires_grad, backward_hooks)
        DINEMO_CHECK(a.size() == 3 && objs_[a[0]].kind == Kind::kTensor, where_,
                     ": _rebuild_parameter called with other than (tensor, requires_grad, hooks) at byte ", at);
        return a[0];
      case Callable::kStorageType: break;
    }
    Fail(where_, ": REDUCE of a storage type at byte ", at);
  }

  std::span<const std::uint8_t> code_;
  std::size_t pos_ = 0;
  std::string where_;
  const CheckpointLimits& limits_;
  std::vector<Obj> objs_;
  std::vector<std::uint32_t> stack_;
  std::vector<std::size_t> marks_;
  std::unordered_map<std::size_t, std::uint32_t> memo_;
};

// ------------------------------------------------------------------------------------------------
// The zip archive.
// ------------------------------------------------------------------------------------------------

class Archive {
 public:
  Archive(zip_source_t* src, const std::string& file) : file_(file) {
    zip_error_t err;
    zip_error_init(&err);
    zip_ = zip_open_from_source(src, ZIP_RDONLY, &err);
    if (zip_ == nullptr) {
      const std::string msg = zip_error_strerror(&err);
      zip_error_fini(&err);
      zip_source_free(src);
      Fail(file, ": not a readable zip archive (", msg, ")");
    }
    zip_error_fini(&err);
  }
  ~Archive() { zip_discard(zip_); }
  Archive(const Archive&) = delete;
  Archive& operator=(const Archive&) = delete;

  [[nodiscard]] std::int64_t NumEntries() const { return zip_get_num_entries(zip_, 0); }
  [[nodiscard]] std::string Name(std::int64_t i) const {
    const char* n = zip_get_name(zip_, static_cast<zip_uint64_t>(i), 0);
    DINEMO_CHECK(n != nullptr, file_, ": zip entry ", i, " has no name (", zip_strerror(zip_), ")");
    return n;
  }
  [[nodiscard]] bool Has(const std::string& name) const { return zip_name_locate(zip_, name.c_str(), 0) >= 0; }

  /// The bytes of entry `name`: at most `max_bytes`, exactly `exact` where given. The entry is read
  /// to its end so that libzip checks its CRC, and memory grows with the bytes actually read.
  [[nodiscard]] std::vector<std::uint8_t> Read(const std::string& name, std::size_t max_bytes,
                                               std::optional<std::size_t> exact) const {
    const zip_int64_t index = zip_name_locate(zip_, name.c_str(), 0);
    DINEMO_CHECK(index >= 0, file_, ": zip entry ", name, " is missing");
    zip_stat_t st;
    zip_stat_init(&st);
    DINEMO_CHECK(zip_stat_index(zip_, static_cast<zip_uint64_t>(index), 0, &st) == 0 && (st.valid & ZIP_STAT_SIZE),
                 file_, ": cannot stat zip entry ", name, " (", zip_strerror(zip_), ")");
    DINEMO_CHECK(st.size <= max_bytes, file_, ": zip entry ", name, " has ", st.size, " bytes, more than the limit ",
                 max_bytes);
    DINEMO_CHECK(!exact || st.size == *exact, file_, ": zip entry ", name, " has ", st.size, " bytes, expected ",
                 exact.value_or(0));
    const std::unique_ptr<zip_file_t, int (*)(zip_file_t*)> f(zip_fopen_index(zip_, static_cast<zip_uint64_t>(index), 0),
                                                               zip_fclose);
    DINEMO_CHECK(f != nullptr, file_, ": cannot open zip entry ", name, " (", zip_strerror(zip_), ")");
    std::vector<std::uint8_t> bytes;
    bytes.reserve(std::min<std::size_t>(st.size, std::size_t{64} << 20));
    constexpr std::size_t kChunk = std::size_t{1} << 20;
    for (;;) {
      const std::size_t have = bytes.size();
      DINEMO_CHECK(have <= st.size, file_, ": zip entry ", name, " holds more than its ", st.size, " bytes");
      // What the header declares is left, plus one byte that reveals a longer entry: a small
      // entry costs a small buffer, not a zero-filled chunk.
      const std::size_t want = std::min<std::size_t>(kChunk, static_cast<std::size_t>(st.size) - have + 1);
      bytes.resize(have + want);
      const zip_int64_t got = zip_fread(f.get(), bytes.data() + have, want);
      DINEMO_CHECK(got >= 0, file_, ": cannot read zip entry ", name, " (", zip_file_strerror(f.get()), ")");
      bytes.resize(have + static_cast<std::size_t>(got));
      if (got == 0) break;
    }
    DINEMO_CHECK(bytes.size() == st.size, file_, ": zip entry ", name, " holds ", bytes.size(),
                 " bytes, its header says ", st.size);
    return bytes;
  }

 private:
  std::string file_;
  zip_t* zip_ = nullptr;
};

void RefuseNonZip(std::span<const std::uint8_t> head, const std::string& file) {
  // A legacy torch.save file starts with a protocol-2 pickle of its magic number (LONG1).
  DINEMO_CHECK(!(head.size() >= 3 && head[0] == 0x80 && head[1] == 0x02 && head[2] == 0x8a), file,
               ": a legacy torch.save file (not a zip: written by torch < 1.6 or with "
               "_use_new_zipfile_serialization=False); load it in PyTorch and torch.save it again");
  DINEMO_CHECK(head.size() >= 4 && head[0] == 'P' && head[1] == 'K', file,
               ": not a torch.save zip file (no zip signature)");
}

class Flattener {
 public:
  Flattener(const Unpickler& p, const Archive& zip, std::string prefix, const std::string& file,
            const CheckpointLimits& limits)
      : p_(p), zip_(zip), prefix_(std::move(prefix)), file_(file), limits_(limits) {}

  /// Collects the tensors of `dict` (nested dicts flattened with '.') and counts the views of
  /// each storage, so that Finish can free a storage once its last view is read.
  void Walk(std::uint32_t dict, const std::string& name, int depth) {
    DINEMO_CHECK(depth <= limits_.max_depth, file_, ": dicts nested deeper than ", limits_.max_depth, " at '", name, "'");
    const Obj& d = p_.obj(dict);
    for (std::size_t k = 0; k + 1 < d.items.size(); k += 2) {
      const Obj& key = p_.obj(d.items[k]);
      DINEMO_CHECK(key.kind == Kind::kString, file_, ": a ", KindName(key.kind), " key in dict '", name,
                   "' (state dict keys are strings)");
      const std::string full = name.empty() ? key.s : name + "." + key.s;
      const Obj& v = p_.obj(d.items[k + 1]);
      if (v.kind == Kind::kDict) {
        Walk(d.items[k + 1], full, depth + 1);
      } else if (v.kind == Kind::kTensor) {
        DINEMO_CHECK(pending_.size() < limits_.max_tensors, file_, ": more than ", limits_.max_tensors, " tensors");
        pending_.emplace_back(full, d.items[k + 1]);
        ++views_[p_.obj(v.storage).s];
      }
    }
  }

  /// Reads every collected tensor; each storage is read once and freed after its last view.
  void Finish(TensorDict& out) {
    for (const auto& [name, index] : pending_) {
      const Obj& t = p_.obj(index);
      DINEMO_CHECK(!out.count(name), file_, ": tensor '", name, "' appears twice");
      out.emplace(name, Materialise(t, name));
      const std::string& key = p_.obj(t.storage).s;
      if (--views_[key] == 0) storages_.erase(key);
    }
  }

 private:
  struct Storage {
    StoredType type;
    std::int64_t numel;
    std::vector<std::uint8_t> bytes;
  };

  CheckpointTensor Materialise(const Obj& t, const std::string& name) {
    const Obj& s = p_.obj(t.storage);
    const std::string where = file_ + ": tensor '" + name + "'";
    auto it = storages_.find(s.s);
    if (it == storages_.end()) {
      const std::size_t bytes = static_cast<std::size_t>(s.i) * detail::Info(s.type).bytes;
      Storage st{s.type, s.i, zip_.Read(prefix_ + "data/" + s.s, limits_.max_tensor_bytes, bytes)};
      it = storages_.emplace(s.s, std::move(st)).first;
    }
    const Storage& st = it->second;
    DINEMO_CHECK(st.type == s.type && st.numel == s.i, where, ": storage ", s.s,
                 " is referenced with two different types or sizes");
    CheckpointTensor out;
    out.shape = t.shape;
    out.dtype = detail::Info(s.type).name;
    const std::size_t numel = detail::CheckedNumel(t.shape, limits_, where);
    DINEMO_CHECK(t.i >= 0, where, ": negative storage offset ", t.i);
    if (numel > 0) {
      // The last element the view reads, in overflow-checked arithmetic.
      std::uint64_t last = static_cast<std::uint64_t>(t.i);
      for (std::size_t k = 0; k < t.shape.size(); ++k) {
        DINEMO_CHECK(t.stride[k] >= 0, where, ": negative stride ", t.stride[k]);
        const auto span = static_cast<std::uint64_t>(t.shape[k] - 1);
        const auto stride = static_cast<std::uint64_t>(t.stride[k]);
        DINEMO_CHECK(stride == 0 || span <= (std::numeric_limits<std::uint64_t>::max() - last) / stride, where,
                     ": strides overflow");
        last += span * stride;
      }
      DINEMO_CHECK(last < static_cast<std::uint64_t>(st.numel), where, ": offset ", t.i, ", shape and strides reach element ",
                   last, " of a storage of ", st.numel);
    }
    out.values.resize(numel);
    detail::GatherStrided(st.type, st.bytes.data(), t.i, t.shape, t.stride, out.values.data());
    return out;
  }

  const Unpickler& p_;
  const Archive& zip_;
  std::string prefix_;
  const std::string& file_;
  const CheckpointLimits& limits_;
  std::unordered_map<std::string, Storage> storages_;
  std::vector<std::pair<std::string, std::uint32_t>> pending_;  // name, tensor object
  std::unordered_map<std::string, std::size_t> views_;           // storage key → unread views
};

/// The libzip source `make(&error)` creates, or dinemo::Error naming `file`.
template <typename Make>
zip_source_t* MakeSource(const std::string& file, Make&& make) {
  zip_error_t err;
  zip_error_init(&err);
  zip_source_t* src = make(&err);
  const std::string msg = src == nullptr ? zip_error_strerror(&err) : "";
  zip_error_fini(&err);
  DINEMO_CHECK(src != nullptr, file, ": ", msg);
  return src;
}

TensorDict ReadArchive(Archive& zip, const std::string& file, const CheckpointLimits& limits) {
  DINEMO_CHECK(zip.NumEntries() > 0, file, ": an empty zip archive");
  // torch names every record <archive>/..., the archive folder being the first entry's.
  const std::string first = zip.Name(0);
  const auto slash = first.find('/');
  DINEMO_CHECK(slash != std::string::npos && slash > 0, file, ": zip entry '", first,
               "' is not in an archive folder (not a torch.save file)");
  const std::string prefix = first.substr(0, slash + 1);
  DINEMO_CHECK(zip.Has(prefix + "data.pkl"), file, ": no ", prefix, "data.pkl (not a torch.save file)");
  if (zip.Has(prefix + "byteorder")) {
    const auto order = zip.Read(prefix + "byteorder", 16, std::nullopt);
    DINEMO_CHECK(std::string(order.begin(), order.end()) == "little", file, ": byteorder is not 'little'");
  }
  const auto pickle = zip.Read(prefix + "data.pkl", limits.max_pickle_bytes, std::nullopt);
  Unpickler p(pickle, file + ": " + prefix + "data.pkl", limits);
  const std::uint32_t root = p.Run();
  DINEMO_CHECK(p.obj(root).kind == Kind::kDict, file, ": the pickle holds a ", KindName(p.obj(root).kind),
               ", not a state dict");
  TensorDict out;
  Flattener flat(p, zip, prefix, file, limits);
  flat.Walk(root, "", 0);
  flat.Finish(out);
  return out;
}

}  // namespace

TensorDict ReadTorchCheckpointBytes(std::span<const std::uint8_t> bytes, const std::string& name,
                                    const CheckpointLimits& limits) {
  limits.Check();
  RefuseNonZip(bytes.first(std::min<std::size_t>(bytes.size(), 4)), name);
  Archive zip(MakeSource(name, [&](zip_error_t* err) {
                return zip_source_buffer_create(bytes.data(), bytes.size(), 0, err);
              }),
              name);
  return ReadArchive(zip, name, limits);
}

TensorDict ReadTorchCheckpoint(const std::string& path, const CheckpointLimits& limits) {
  limits.Check();
  std::array<std::uint8_t, 4> head{};
  std::size_t got = 0;
  {
    std::ifstream in(path, std::ios::binary);
    DINEMO_CHECK(in.good(), path, ": cannot open the checkpoint");
    in.read(reinterpret_cast<char*>(head.data()), head.size());
    got = static_cast<std::size_t>(in.gcount());
  }
  RefuseNonZip(std::span<const std::uint8_t>(head.data(), got), path);
  Archive zip(MakeSource(path, [&](zip_error_t* err) { return zip_source_file_create(path.c_str(), 0, -1, err); }),
              path);
  return ReadArchive(zip, path, limits);
}

}  // namespace dinemo::backbone
