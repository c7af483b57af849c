#include "app/message_json.h"

#include <google/protobuf/descriptor.h>

namespace visa::app {
namespace {

using google::protobuf::FieldDescriptor;

// Element `i` of repeated field `f`, or the field itself when i < 0.
nlohmann::json FieldValue(const google::protobuf::Message& m, const FieldDescriptor* f, int i) {
  const google::protobuf::Reflection* r = m.GetReflection();
  const bool rep = i >= 0;
  switch (f->cpp_type()) {
    case FieldDescriptor::CPPTYPE_INT32:
      return rep ? r->GetRepeatedInt32(m, f, i) : r->GetInt32(m, f);
    case FieldDescriptor::CPPTYPE_INT64:
      return rep ? r->GetRepeatedInt64(m, f, i) : r->GetInt64(m, f);
    case FieldDescriptor::CPPTYPE_UINT32:
      return rep ? r->GetRepeatedUInt32(m, f, i) : r->GetUInt32(m, f);
    case FieldDescriptor::CPPTYPE_UINT64:
      return rep ? r->GetRepeatedUInt64(m, f, i) : r->GetUInt64(m, f);
    case FieldDescriptor::CPPTYPE_DOUBLE:
      return rep ? r->GetRepeatedDouble(m, f, i) : r->GetDouble(m, f);
    case FieldDescriptor::CPPTYPE_FLOAT:
      return rep ? r->GetRepeatedFloat(m, f, i) : r->GetFloat(m, f);
    case FieldDescriptor::CPPTYPE_BOOL:
      return rep ? r->GetRepeatedBool(m, f, i) : r->GetBool(m, f);
    case FieldDescriptor::CPPTYPE_ENUM:
      return (rep ? r->GetRepeatedEnum(m, f, i) : r->GetEnum(m, f))->name();
    case FieldDescriptor::CPPTYPE_STRING:
      return rep ? r->GetRepeatedString(m, f, i) : r->GetString(m, f);
    case FieldDescriptor::CPPTYPE_MESSAGE:
      return MessageToJson(rep ? r->GetRepeatedMessage(m, f, i) : r->GetMessage(m, f));
  }
  return nullptr;
}

}  // namespace

nlohmann::json MessageToJson(const google::protobuf::Message& m) {
  nlohmann::json j = nlohmann::json::object();
  const google::protobuf::Descriptor* d = m.GetDescriptor();
  for (int k = 0; k < d->field_count(); ++k) {
    const FieldDescriptor* f = d->field(k);
    if (f->is_repeated()) {
      nlohmann::json a = nlohmann::json::array();
      const int n = m.GetReflection()->FieldSize(m, f);
      for (int i = 0; i < n; ++i) a.push_back(FieldValue(m, f, i));
      j[f->name()] = std::move(a);
    } else if (f->has_presence() && !m.GetReflection()->HasField(m, f)) {
      j[f->name()] = nullptr;  // an optional field that is not set
    } else {
      j[f->name()] = FieldValue(m, f, -1);
    }
  }
  return j;
}

}  // namespace visa::app
