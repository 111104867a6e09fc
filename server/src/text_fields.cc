#include "text_fields.h"

#include <mutex>
#include <string>
#include <unordered_map>

#include <google/protobuf/descriptor.h>

namespace vtim {
namespace {

using google::protobuf::Descriptor;
using google::protobuf::FieldDescriptor;
using google::protobuf::Message;
using google::protobuf::Reflection;

// Whether messages of type `d` hold a bytes field, directly or in a nested message.
class TextIndex {
 public:
  bool HoldsText(const Descriptor* d) {
    std::lock_guard<std::mutex> lock(mu_);
    return Visit(d);
  }

 private:
  bool Visit(const Descriptor* d) {  // REQUIRES: mu_ held
    auto [it, fresh] = holds_.emplace(d, false);
    if (!fresh) return it->second;  // known, or being visited (a recursive type)
    bool holds = false;
    for (int i = 0; i < d->field_count(); ++i) {
      const FieldDescriptor* f = d->field(i);
      if (f->type() == FieldDescriptor::TYPE_BYTES || f->type() == FieldDescriptor::TYPE_STRING) holds = true;
      if (f->type() == FieldDescriptor::TYPE_MESSAGE && Visit(f->message_type())) holds = true;
    }
    holds_[d] = holds;
    return holds;
  }

  std::mutex mu_;
  std::unordered_map<const Descriptor*, bool> holds_;  // GUARDED_BY(mu_)
};

TextIndex& Index() {
  static TextIndex* index = new TextIndex();  // never destroyed: used by server threads to the end
  return *index;
}

Status Bad(const std::string& field, size_t at, size_t size) {
  return Status::InvalidArgument(field + ": not UTF-8 text (byte " + std::to_string(at) + " of " +
                                 std::to_string(size) + ")");
}

Status Check(const Message& m, const std::string& prefix) {
  const Descriptor* d = m.GetDescriptor();
  if (!Index().HoldsText(d)) return Status::Ok();
  const Reflection* r = m.GetReflection();
  std::string scratch;
  for (int i = 0; i < d->field_count(); ++i) {
    const FieldDescriptor* f = d->field(i);
    const bool text = f->type() == FieldDescriptor::TYPE_BYTES || f->type() == FieldDescriptor::TYPE_STRING;
    const bool nested = f->type() == FieldDescriptor::TYPE_MESSAGE && Index().HoldsText(f->message_type());
    if (!text && !nested) continue;
    const std::string name = prefix + f->name();
    size_t bad = 0;
    if (f->is_repeated()) {
      const int n = r->FieldSize(m, f);
      for (int k = 0; k < n; ++k) {
        const std::string item = name + "[" + std::to_string(k) + "]";
        if (text) {
          const std::string& s = r->GetRepeatedStringReference(m, f, k, &scratch);
          if (!IsUtf8(s.data(), s.size(), &bad)) return Bad(item, bad, s.size());
        } else {
          VTIM_RETURN_IF_ERROR(Check(r->GetRepeatedMessage(m, f, k), item + "."));
        }
      }
    } else if (text) {
      const std::string& s = r->GetStringReference(m, f, &scratch);
      if (!IsUtf8(s.data(), s.size(), &bad)) return Bad(name, bad, s.size());
    } else if (r->HasField(m, f)) {
      VTIM_RETURN_IF_ERROR(Check(r->GetMessage(m, f), name + "."));
    }
  }
  return Status::Ok();
}

}  // namespace

bool IsUtf8(const char* text, size_t n, size_t* bad) {
  const auto* s = reinterpret_cast<const unsigned char*>(text);
  size_t i = 0;
  while (i < n) {
    const unsigned char c = s[i];
    if (c < 0x80) {
      ++i;
      continue;
    }
    size_t len = 0;
    uint32_t cp = 0, min = 0;
    if ((c & 0xE0) == 0xC0) {
      len = 2, cp = c & 0x1F, min = 0x80;
    } else if ((c & 0xF0) == 0xE0) {
      len = 3, cp = c & 0x0F, min = 0x800;
    } else if ((c & 0xF8) == 0xF0) {
      len = 4, cp = c & 0x07, min = 0x10000;
    }
    bool ok = len != 0 && i + len <= n;
    for (size_t k = 1; ok && k < len; ++k) {
      ok = (s[i + k] & 0xC0) == 0x80;
      cp = (cp << 6) | (s[i + k] & 0x3F);
    }
    ok = ok && cp >= min && cp <= 0x10FFFF && !(cp >= 0xD800 && cp <= 0xDFFF);
    if (!ok) {
      if (bad) *bad = i;
      return false;
    }
    i += len;
  }
  return true;
}

Status CheckTextFields(const Message& m) { return Check(m, ""); }

}  // namespace vtim
